"""``roadside/HighwayTraffic-v0``: the highway roads with IDM traffic all around the car.

``HighwayRoad`` with its simulation extended by a ``Fleet`` (highway-env's IDM, vectorised):
vehicles ahead, behind and beside the car on every lane, their spacing and speeds drawn per
episode from the env's random generator at ``density`` and ``speed_range``. A crash with any
of them ends the episode (``info["crashed"]``, −100 as on HighwayRoad). An instance names a
``target_vehicle`` (an index into the fleet): the env reports the gap to it every step, and
whether a crash was with it, so the crash threat model reads off the windows' ``info``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from roadside.envs.highway.constants import DT
from roadside.envs.highway.env import HighwayRoad
from roadside.envs.highway_traffic.fleet import LENGTH, WIDTH, Fleet, LaneTable, boxes, overlapping

ROAD_PATH = ("a", "b", "c", "d")


def box_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two convex quads ``(4, 2)``: 0 when they overlap, else the least
    distance from a corner of one to an edge of the other."""
    if overlapping(a[None], b[None])[0, 0]:
        return 0.0
    best = math.inf
    for p, q in ((a, b), (b, a)):
        s0, s1 = q, np.roll(q, -1, axis=0)  # edges of q
        d = s1 - s0
        t = np.clip(np.einsum("pkd,kd->pk", p[:, None] - s0[None], d) / np.einsum("kd,kd->k", d, d), 0.0, 1.0)
        nearest = s0[None] + t[..., None] * d[None]
        best = min(best, float(np.sqrt(np.min(np.sum((p[:, None] - nearest) ** 2, axis=-1)))))
    return best


class HighwayTraffic(HighwayRoad):
    """
    ## Description
    ``HighwayRoad`` (same roads, car, view, actions and rewards; its docstring) with traffic:
    on every lane, IDM vehicles from ``behind`` metres behind the car's start to ``ahead``
    metres ahead of it, spaced ``min_gap`` plus an exponential gap (mean spacing
    ``100 / density`` m, so ``density`` is vehicles per 100 m of lane), none within
    ``clear`` metres of the car in its own lane; each drives at a target speed drawn uniformly
    from ``speed_range`` (clipped by IDM to the lanes' 20 m/s limit) and starts at it. They keep
    their lanes (no MOBIL lane changes), follow the vehicle ahead of them in their lane (the
    car included) by highway-env's IDM, and are drawn blue in the view. The car starts at
    ``ego_speed`` unless the reset options give ``start_speed``.

    ## Info
    HighwayRoad's, plus ``crashed_into`` (index of the vehicle the car hit, −1 none),
    ``ttc`` [s] (the least time to collision with a vehicle on the car's lane: gap along the
    lane, bumper to bumper, over the closing speed; ``inf`` when nobody closes in, as
    highway-env's time-to-collision observation counts it) and, with a ``target_vehicle``,
    ``target_gap`` [m] (distance between the car's box and the target's, 0 at contact) and
    ``target_hit`` (the crash was with the target).

    ## Arguments
    HighwayRoad's (``traffic`` is not accepted: the fleet is the traffic), and ``density``,
    ``speed_range``, ``ahead``, ``behind``, ``min_gap``, ``clear``, ``ego_speed``,
    ``target_vehicle`` (int or None).
    """

    def __init__(self, road: str = "straight", render_mode: str | None = None, density: float = 2.0,
                 speed_range: tuple[float, float] = (14.0, 20.0), ahead: float = 120.0, behind: float = 40.0,
                 min_gap: float = 15.0, clear: float = 25.0, ego_speed: float = 17.0,
                 target_vehicle: int | None = None, **shape: Any) -> None:
        if "traffic" in shape or "traffic_vehicles" in shape:
            raise ValueError("HighwayTraffic draws its own traffic; 'traffic' and 'traffic_vehicles' are not accepted")
        super().__init__(road=road, render_mode=render_mode, **shape)
        for name, value in (("density", density), ("ahead", ahead), ("behind", behind), ("min_gap", min_gap),
                            ("clear", clear), ("ego_speed", ego_speed)):
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name}={value!r} is not accepted; expected a finite number >= 0")
        lo, hi = (float(v) for v in speed_range)
        if not 0 <= lo <= hi:
            raise ValueError(f"speed_range={speed_range!r} is not accepted; expected (low, high) with 0 <= low <= high")
        if target_vehicle is not None and (not isinstance(target_vehicle, (int, np.integer)) or target_vehicle < 0):
            raise ValueError(f"target_vehicle={target_vehicle!r} is not accepted; expected None or an index >= 0")
        self.density, self.speed_range = float(density), (lo, hi)
        self.ahead, self.behind, self.min_gap, self.clear = float(ahead), float(behind), float(min_gap), float(clear)
        self.ego_speed = float(ego_speed)
        self.target_vehicle = None if target_vehicle is None else int(target_vehicle)
        self.lanes_table = LaneTable.of(self.network, ROAD_PATH)
        self.fleet = Fleet(self.lanes_table)
        self._crashed_into = -1

    # ---------------------------------------------------------------- gymnasium API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        if options.get("start_speed") is None:
            options["start_speed"] = self.ego_speed
        self._crashed_into = -1
        self.fleet = Fleet(self.lanes_table)  # empty while HighwayRoad.reset draws the first frame
        super().reset(seed=seed, options=options)
        self._place_traffic()
        if self.target_vehicle is not None and self.target_vehicle >= len(self.fleet):
            raise ValueError(f"target_vehicle={self.target_vehicle} is not accepted: this start has "
                             f"{len(self.fleet)} vehicles (0..{len(self.fleet) - 1})")
        obs = self._observe()
        return obs, self._info(progress=0.0, off_road=False, finished=False)

    # ---------------------------------------------------------------- traffic

    def _place_traffic(self) -> None:
        """Rule of the layout (the class docstring), drawn from ``self.np_random`` lane by lane."""
        rng, ego = self.np_random, self.vehicle
        ego_lane = int(ego.lane_index[2])
        mean_gap = 100.0 / self.density if self.density > 0 else math.inf
        lon, lane, edge, speed = [], [], [], []
        for k in range(self.shape.lanes):
            s = ego.road_s - self.behind + float(rng.uniform(0.0, min(mean_gap, self.ahead + self.behind)))
            while s <= ego.road_s + self.ahead and math.isfinite(mean_gap):
                if 0.0 <= s <= self.road_length and not (k == ego_lane and abs(s - ego.road_s) < self.clear):
                    e, on_lane = self._lane_coordinate(s, k)
                    lon.append(on_lane)
                    lane.append(k)
                    edge.append(e)
                    speed.append(float(rng.uniform(*self.speed_range)))
                s += self.min_gap + float(rng.exponential(max(mean_gap - self.min_gap, 1e-9)))
        self.fleet.place(np.array(lon), np.array(lane, np.int64), np.array(edge, np.int64), np.array(speed),
                         np.array(speed))

    def _lane_coordinate(self, s: float, lane: int) -> tuple[int, float]:
        """The edge and lane-longitudinal coordinate of centre-line coordinate ``s`` on ``lane``
        (on a bend the lanes' arcs are longer or shorter than the centre line's)."""
        t = self.lanes_table
        for e, sec in enumerate(self.sections):
            if s <= sec.s0 + sec.length or e == len(self.sections) - 1:
                return e, (s - sec.s0) * t.length[e, lane] / sec.length
        raise AssertionError("unreachable")

    def _simulate(self) -> None:
        ego, fleet = self.vehicle, self.fleet
        velocity = ego.speed * np.array([math.cos(ego.heading), math.sin(ego.heading)])
        fleet.act(ego.position[None], velocity[None])
        self.road.act()  # the ego's command (set by drive) stays
        self.road.step(DT)
        fleet.step(DT)
        if len(fleet) == 0:
            return
        fb = fleet.boxes()
        hit = overlapping(self._ego_corners()[None], fb)[0]
        if hit.any() and not ego.crashed:
            ego.crashed = True
            self._crashed_into = int(np.nonzero(hit)[0][np.argmin(self._distances()[hit])])
        fleet.crashed |= hit
        fleet.crashed |= overlapping(fb, fb, among=True).any(axis=1)

    def _distances(self) -> np.ndarray:
        return np.hypot(self.fleet.x - self.vehicle.position[0], self.fleet.y - self.vehicle.position[1])

    def _traffic(self) -> list[tuple[float, float, float, float, float]]:
        f = self.fleet
        return [(float(x), float(y), float(h), LENGTH, WIDTH) for x, y, h in zip(f.x, f.y, f.heading)]

    # ---------------------------------------------------------------- queries

    def lane_neighbours(self) -> tuple[float, float, float, float]:
        """``(gap ahead, speed ahead, gap behind, speed behind)`` on the car's lane, bumper to
        bumper along the road [m, m/s] (``inf`` gap and the car's own speed where nobody is):
        what a privileged driver keeps its distance by."""
        ego, f = self.vehicle, self.fleet
        if len(f) == 0:
            return math.inf, float(ego.speed), math.inf, float(ego.speed)
        ds, same = self._lane_offsets_of_fleet()
        ahead, behind = same & (ds >= 0), same & (ds < 0)
        gap_a = gap_b = math.inf
        v_a = v_b = float(ego.speed)
        if ahead.any():
            j = np.nonzero(ahead)[0][np.argmin(ds[ahead])]
            gap_a, v_a = float(ds[j] - LENGTH), float(self._projected_speeds()[j])
        if behind.any():
            j = np.nonzero(behind)[0][np.argmax(ds[behind])]
            gap_b, v_b = float(-ds[j] - LENGTH), float(self._projected_speeds()[j])
        return gap_a, v_a, gap_b, v_b

    def _lane_offsets_of_fleet(self) -> tuple[np.ndarray, np.ndarray]:
        """Each vehicle's road-coordinate offset from the car (+ ahead) and whether it is on the
        car's lane (its lane id is the car's nearest lane)."""
        ego, f, t = self.vehicle, self.fleet, self.lanes_table
        ego_lane = int(ego.lane_index[2])
        lon = f.closest_lon  # along its closest lane, scaled to the centre line below
        s0 = np.array([sec.s0 for sec in self.sections])[f.closest_edge]
        scale = np.array([sec.length for sec in self.sections])[f.closest_edge] / t.length[f.closest_edge, f.lane]
        return s0 + lon * scale - ego.road_s, f.lane == ego_lane

    def _projected_speeds(self) -> np.ndarray:
        ego, f = self.vehicle, self.fleet
        return f.speed * np.cos(f.heading - ego.heading)

    def time_to_collision(self) -> float:
        """The least time to collision on the car's lane (the ``ttc`` of ``info``)."""
        ego, f = self.vehicle, self.fleet
        if len(f) == 0:
            return math.inf
        if ego.crashed:
            return 0.0
        ds, same = self._lane_offsets_of_fleet()
        gap = np.abs(ds) - LENGTH
        closing = np.where(ds >= 0, ego.speed - self._projected_speeds(), self._projected_speeds() - ego.speed)
        ttc = np.where(same & (closing > 0), np.maximum(gap, 0.0) / np.where(closing > 0, closing, 1.0), np.inf)
        return float(ttc.min())

    def target_gap(self) -> float:
        """Distance [m] between the car's box and the target vehicle's (0 at contact)."""
        if self.target_vehicle is None:
            raise ValueError("this env has no target_vehicle")
        k = self.target_vehicle
        f = self.fleet
        target = boxes(np.array([[f.x[k], f.y[k]]]), np.array([f.heading[k]]))[0]
        return box_gap(self._ego_corners(), target)

    def fleet_state(self) -> np.ndarray:
        """``(N, 5)`` x, y, heading, speed, lane of every vehicle (a copy)."""
        f = self.fleet
        return np.stack([f.x, f.y, f.heading, f.speed, f.lane.astype(float)], axis=-1)

    def _info(self, progress: float, off_road: bool, finished: bool) -> dict[str, Any]:
        info = super()._info(progress, off_road, finished)
        info["crashed_into"] = self._crashed_into
        info["ttc"] = self.time_to_collision()
        if self.target_vehicle is not None and self.target_vehicle < len(self.fleet):  # (not while placing)
            info["target_gap"] = self.target_gap()
            info["target_hit"] = self._crashed_into == self.target_vehicle
        return info


