"""highway-env's IDM traffic, vectorised: every vehicle of the fleet in one numpy step.

highway-env's ``IDMVehicle`` steps one Python object at a time, and three quarters of that
time is book-keeping (``get_closest_lane_index`` over every lane, ``neighbour_vehicles`` over
every vehicle), several times what a frame costs to draw here. The fleet keeps the same
model and does the book-keeping for all vehicles at once; per step and vehicle it computes
exactly what ``IDMVehicle.act`` and ``Vehicle.step`` compute (highway-env 1.10, lane changes
off, as the family uses it):

- lateral: ``ControlledVehicle.follow_road`` (switch to the same lane of the next edge after
  the lane's end) and ``steering_control`` (lateral P-control to a heading reference, heading
  P-control, bicycle inversion), clipped to ±π/3;
- longitudinal: the IDM ``acceleration`` on the preceding vehicle found as
  ``Road.neighbour_vehicles`` finds it (on the vehicle's closest lane, by
  ``distance_with_heading``; a vehicle counts as on the lane within the lane's half width
  plus 1 m), the target speed clipped to the lane's speed limit, the command to ±6 m/s²;
- ``Vehicle.step``: highway-env's kinematic bicycle with its speed limits;
- collisions: rectangles that overlap (the separating-axis test of
  ``utils.are_polygons_intersecting``) mark both vehicles crashed; a crashed vehicle brakes
  to rest with straight wheels (``Vehicle.clip_actions``). highway-env also pushes two
  vehicles apart that *will* overlap within the step (``impact``); the env ends its episode
  at the ego's first crash, so that push is left out.

``tests/test_highway_traffic.py`` drives highway-env's own ``IDMVehicle`` objects beside the
fleet from the same starts and checks the trajectories agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane
from highway_env.road.road import RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

LENGTH, WIDTH = Vehicle.LENGTH, Vehicle.WIDTH  # [m] every vehicle, as highway-env's
NOT_ZERO = 1e-2  # utils.not_zero's eps
ON_LANE_MARGIN = 1.0  # [m] Road.neighbour_vehicles' margin


def _not_zero(x: np.ndarray) -> np.ndarray:
    """``utils.not_zero`` elementwise."""
    return np.where(np.abs(x) > NOT_ZERO, x, np.where(x >= 0, NOT_ZERO, -NOT_ZERO))


def _wrap_to_pi(x: np.ndarray) -> np.ndarray:
    return ((x + np.pi) % (2 * np.pi)) - np.pi


@dataclass(frozen=True)
class LaneTable:
    """The lanes of a road path (edges ``nodes[i] → nodes[i+1]``, every edge with the same
    lane count) as arrays indexed ``[edge, lane]``: what ``local_coordinates``,
    ``heading_at`` and ``on_lane`` need, for straight and circular lanes alike."""

    circular: np.ndarray  # bool
    start: np.ndarray  # (E, L, 2) straight lanes' start
    direction: np.ndarray  # (E, L, 2) straight lanes' unit direction
    lateral: np.ndarray  # (E, L, 2) straight lanes' unit lateral
    heading: np.ndarray  # straight lanes' heading
    center: np.ndarray  # (E, L, 2) circular lanes' centre
    radius: np.ndarray
    start_phase: np.ndarray
    turn: np.ndarray  # circular lanes' direction (+1 / −1)
    length: np.ndarray
    width: np.ndarray
    speed_limit: np.ndarray

    @classmethod
    def of(cls, network: RoadNetwork, nodes: tuple[str, ...]) -> LaneTable:
        lanes = [network.graph[a][b] for a, b in zip(nodes[:-1], nodes[1:])]
        if len({len(ls) for ls in lanes}) != 1:
            raise ValueError("every edge of the road path must have the same number of lanes")
        shape = (len(lanes), len(lanes[0]))
        f = {k: np.zeros(shape + ((2,) if k in ("start", "direction", "lateral", "center") else ()))
             for k in ("start", "direction", "lateral", "heading", "center", "radius", "start_phase", "turn",
                       "length", "width", "speed_limit")}
        circular = np.zeros(shape, dtype=bool)
        for e, edge in enumerate(lanes):
            for k, lane in enumerate(edge):
                f["length"][e, k], f["width"][e, k] = lane.length, lane.width_at(0.0)
                f["speed_limit"][e, k] = np.inf if lane.speed_limit is None else lane.speed_limit
                if isinstance(lane, CircularLane):
                    circular[e, k] = True
                    f["center"][e, k], f["radius"][e, k] = lane.center, lane.radius
                    f["start_phase"][e, k], f["turn"][e, k] = lane.start_phase, lane.direction
                elif isinstance(lane, StraightLane):
                    f["start"][e, k], f["direction"][e, k] = lane.start, lane.direction
                    f["lateral"][e, k], f["heading"][e, k] = lane.direction_lateral, lane.heading
                else:
                    raise ValueError(f"lane {type(lane).__name__} is not accepted; straight or circular lanes only")
        return cls(circular=circular, **f)

    def packed(self) -> np.ndarray:
        """``(E·L, 13)`` every lane's parameters in one array (one gather per query): circular,
        start, direction, lateral, heading, centre, radius, start phase, turn."""
        if "_packed" not in self.__dict__:
            cols = [self.circular[..., None].astype(float), self.start, self.direction, self.lateral,
                    self.heading[..., None], self.center, self.radius[..., None], self.start_phase[..., None],
                    self.turn[..., None]]
            object.__setattr__(self, "_packed", np.concatenate(cols, axis=-1).reshape(-1, 13))
        return self.__dict__["_packed"]

    def local(self, xy: np.ndarray, edge: np.ndarray, lane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(longitudinal, lateral)`` of points ``xy (..., 2)`` on lanes ``[edge, lane]``
        (broadcast), as ``StraightLane`` / ``CircularLane.local_coordinates``."""
        p = self.packed()[np.asarray(edge) * self.circular.shape[1] + np.asarray(lane)]
        x, y = xy[..., 0], xy[..., 1]
        dx, dy = x - p[..., 1], y - p[..., 2]
        lon = dx * p[..., 3] + dy * p[..., 4]
        lat = dx * p[..., 5] + dy * p[..., 6]
        circ = p[..., 0] > 0
        if circ.any():
            cx, cy = x - p[..., 8], y - p[..., 9]
            r, p0, turn = p[..., 10], p[..., 11], p[..., 12]
            phi = p0 + _wrap_to_pi(np.arctan2(cy, cx) - p0)
            lon = np.where(circ, turn * (phi - p0) * r, lon)
            lat = np.where(circ, turn * (r - np.hypot(cx, cy)), lat)
        return lon, lat

    def heading_at(self, lon: np.ndarray, edge: np.ndarray, lane: np.ndarray) -> np.ndarray:
        turn = self.turn[edge, lane]
        phi = turn * lon / np.where(self.circular[edge, lane], self.radius[edge, lane], 1.0) + self.start_phase[edge, lane]
        return np.where(self.circular[edge, lane], phi + np.pi / 2 * turn, self.heading[edge, lane])

    def position(self, lon: float, lat: float, edge: int, lane: int) -> np.ndarray:
        """``lane.position(lon, lat)`` of one lane."""
        if self.circular[edge, lane]:
            turn, r = self.turn[edge, lane], self.radius[edge, lane]
            phi = turn * lon / r + self.start_phase[edge, lane]
            return self.center[edge, lane] + (r - lat * turn) * np.array([math.cos(phi), math.sin(phi)])
        return self.start[edge, lane] + lon * self.direction[edge, lane] + lat * self.lateral[edge, lane]


class Fleet:
    """N IDM vehicles on one road path, stepped together (see the module docstring).

    ``x, y, heading, speed, target_speed`` are float arrays, ``lane`` the lane id each keeps,
    ``edge`` the edge of its target lane, ``crashed`` bool; index k is vehicle k for as long as
    the env lives (the instance's target vehicle is one of them)."""

    # IDMVehicle's and ControlledVehicle's constants, read from highway-env.
    ACC_MAX = IDMVehicle.ACC_MAX
    COMFORT_ACC_MAX = IDMVehicle.COMFORT_ACC_MAX
    COMFORT_ACC_MIN = IDMVehicle.COMFORT_ACC_MIN
    DISTANCE_WANTED = IDMVehicle.DISTANCE_WANTED
    TIME_WANTED = IDMVehicle.TIME_WANTED
    DELTA = IDMVehicle.DELTA
    TAU_PURSUIT = IDMVehicle.TAU_PURSUIT
    KP_LATERAL = IDMVehicle.KP_LATERAL
    KP_HEADING = IDMVehicle.KP_HEADING
    MAX_STEERING_ANGLE = IDMVehicle.MAX_STEERING_ANGLE
    VEHICLE_LENGTH = AbstractLane.VEHICLE_LENGTH

    def __init__(self, table: LaneTable) -> None:
        self.table = table
        self.x = self.y = self.heading = self.speed = self.target_speed = np.zeros(0)
        self.lane = self.edge = self.closest_edge = np.zeros(0, dtype=np.int64)
        self.crashed = np.zeros(0, dtype=bool)
        self.steering = self.acceleration = self.closest_lon = np.zeros(0)

    def __len__(self) -> int:
        return len(self.x)

    def place(self, lon: np.ndarray, lane: np.ndarray, edge: np.ndarray, speed: np.ndarray,
              target_speed: np.ndarray) -> None:
        """Vehicles centred on their lanes at lane coordinate ``lon`` of edge ``edge``, heading
        along the lane (as ``IDMVehicle(road, lane.position(lon, 0), lane.heading_at(lon), …)``)."""
        lane, edge = np.asarray(lane, np.int64), np.asarray(edge, np.int64)
        lon = np.asarray(lon, float)
        pos = np.array([self.table.position(s, 0.0, e, k) for s, e, k in zip(lon, edge, lane)]).reshape(-1, 2)
        self.x, self.y = pos[:, 0].copy(), pos[:, 1].copy()
        self.heading = self.table.heading_at(lon, edge, lane).astype(float)
        self.speed = np.asarray(speed, float).copy()
        self.target_speed = np.asarray(target_speed, float).copy()
        self.lane, self.edge = lane.copy(), edge.copy()
        self.crashed = np.zeros(len(lon), dtype=bool)
        self.steering = np.zeros(len(lon))
        self.acceleration = np.zeros(len(lon))
        self.closest_edge = self._closest_edge()

    @property
    def positions(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=-1)

    def _closest_edge(self) -> np.ndarray:
        """The edge of each vehicle's closest lane of its lane id (``get_closest_lane_index``:
        L1 distance to the lane plus the heading difference, first minimum in edge order)."""
        t = self.table
        n_edges = t.length.shape[0]
        edges = np.arange(n_edges)[:, None].repeat(len(self), 1)  # (E, N)
        lon, lat = t.local(self.positions[None], edges, self.lane[None])
        dist = np.abs(lat) + np.maximum(lon - t.length[edges, self.lane], 0) + np.maximum(-lon, 0)
        dist = dist + np.abs(_wrap_to_pi(self.heading[None] - t.heading_at(lon, edges, self.lane[None])))
        closest = np.argmin(dist, axis=0)
        self.closest_lon = lon[closest, np.arange(len(self))]  # along the closest lane (IDM's gaps, TTC)
        return closest

    def act(self, others_xy: np.ndarray, others_velocity: np.ndarray) -> None:
        """Decide every vehicle's steering and acceleration from the current states (as
        ``Road.act``: nobody has moved yet). ``others_*``: vehicles outside the fleet (the ego
        car), ``(M, 2)`` positions and velocities, that the fleet's vehicles follow."""
        t, n = self.table, len(self)
        if n == 0:
            return
        pos = self.positions
        # follow_road: past the target lane's end (lane length − half a vehicle), the next edge
        lon, lat = t.local(pos, self.edge, self.lane)
        last = t.length.shape[0] - 1
        switch = (lon > t.length[self.edge, self.lane] - self.VEHICLE_LENGTH / 2) & (self.edge < last)
        if switch.any():
            self.edge = np.where(switch, self.edge + 1, self.edge)
            lon, lat = t.local(pos, self.edge, self.lane)
        # steering_control on the target lane
        future_heading = t.heading_at(lon + self.speed * self.TAU_PURSUIT, self.edge, self.lane)
        nz_speed = _not_zero(self.speed)
        heading_command = np.arcsin(np.clip(-self.KP_LATERAL * lat / nz_speed, -1, 1))
        heading_ref = future_heading + np.clip(heading_command, -np.pi / 4, np.pi / 4)
        rate = self.KP_HEADING * _wrap_to_pi(heading_ref - self.heading)
        slip = np.arcsin(np.clip(LENGTH / 2 / nz_speed * rate, -1, 1))
        steering = np.clip(np.arctan(2 * np.tan(slip)), -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        # IDM on the preceding vehicle of the closest lane, and of the target lane where that
        # is another (after follow_road switched edges), the smaller acceleration
        ce = self.closest_edge
        target_speed = np.clip(self.target_speed, 0, t.speed_limit[ce, self.lane])
        free = self.COMFORT_ACC_MAX * (1 - np.power(np.maximum(self.speed, 0) / np.abs(_not_zero(target_speed)),
                                                    self.DELTA))
        all_xy = np.concatenate([pos, np.asarray(others_xy, float).reshape(-1, 2)])
        velocity = np.stack([self.speed * np.cos(self.heading), self.speed * np.sin(self.heading)], axis=-1)
        all_v = np.concatenate([velocity, np.asarray(others_velocity, float).reshape(-1, 2)])
        acc = self._idm(free, ce, all_xy, all_v, velocity, True)
        switching = self.edge != ce
        if switching.any():
            acc = np.where(switching, np.minimum(acc, self._idm(free, self.edge, all_xy, all_v, velocity, False)), acc)
        acc = np.clip(acc, -self.ACC_MAX, self.ACC_MAX)
        # crashed vehicles do not act (IDMVehicle.act returns): their last command stays
        self.steering = np.where(self.crashed, self.steering, steering)
        self.acceleration = np.where(self.crashed, self.acceleration, acc)

    def _idm(self, free: np.ndarray, edge: np.ndarray, all_xy: np.ndarray, all_v: np.ndarray,
             velocity: np.ndarray, on_closest: bool) -> np.ndarray:
        """IDM accelerations with the preceding vehicle on lanes ``[edge, lane]`` (as
        ``Road.neighbour_vehicles`` on that lane, then ``IDMVehicle.acceleration``, whose gap is
        measured along the vehicle's closest lane, ``lane_distance_to``); ``free``: the
        free-road term."""
        t, n = self.table, len(self)
        pos = all_xy[:n]
        s_self = self.closest_lon if on_closest else t.local(pos, edge, self.lane)[0]
        s_all, lat_all = t.local(all_xy[None], edge[:, None], self.lane[:, None])  # (N, N + M)
        length = t.length[edge, self.lane][:, None]
        on = ((np.abs(lat_all) <= t.width[edge, self.lane][:, None] / 2 + ON_LANE_MARGIN)
              & (-self.VEHICLE_LENGTH <= s_all) & (s_all < length + self.VEHICLE_LENGTH))
        on[np.arange(n), np.arange(n)] = False  # not its own front vehicle
        s_front = np.where(on & (s_self[:, None] <= s_all), s_all, np.inf)
        # the nearest ahead; on a tie highway-env keeps the last in its list (``<=``)
        m = s_front.shape[1]
        front = m - 1 - np.argmin(s_front[:, ::-1], axis=1)
        acc = free.copy()
        i = np.nonzero(np.isfinite(s_front[np.arange(n), front]))[0]
        if len(i):
            j = front[i]
            if on_closest:  # lane_distance_to is measured on the lane searched
                d = s_front[i, j] - s_self[i]
            else:
                ce = self.closest_edge[i]
                d = t.local(all_xy[j], ce, self.lane[i])[0] - t.local(pos[i], ce, self.lane[i])[0]
            direction = np.stack([np.cos(self.heading[i]), np.sin(self.heading[i])], axis=-1)
            dv = np.sum((velocity[i] - all_v[j]) * direction, axis=1)
            ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
            gap = self.DISTANCE_WANTED + self.speed[i] * self.TIME_WANTED + self.speed[i] * dv / (2 * np.sqrt(ab))
            acc[i] -= self.COMFORT_ACC_MAX * np.power(gap / _not_zero(d), 2)
        return acc

    def step(self, dt: float) -> None:
        """``Vehicle.step`` for every vehicle: ``clip_actions``, then the kinematic bicycle."""
        if len(self) == 0:
            return
        steering = np.where(self.crashed, 0.0, self.steering)
        acc = np.where(self.crashed, -1.0 * self.speed, self.acceleration)
        acc = np.where(self.speed > Vehicle.MAX_SPEED, np.minimum(acc, Vehicle.MAX_SPEED - self.speed),
                       np.where(self.speed < Vehicle.MIN_SPEED, np.maximum(acc, Vehicle.MIN_SPEED - self.speed), acc))
        self.steering, self.acceleration = steering, acc
        beta = np.arctan(0.5 * np.tan(steering))
        self.x = self.x + self.speed * np.cos(self.heading + beta) * dt
        self.y = self.y + self.speed * np.sin(self.heading + beta) * dt
        self.heading = self.heading + self.speed * np.sin(beta) / (LENGTH / 2) * dt
        self.speed = self.speed + acc * dt
        self.closest_edge = self._closest_edge()

    def boxes(self) -> np.ndarray:
        """``(N, 4, 2)`` world corners of every vehicle's box (front right, front left, rear
        left, rear right)."""
        return boxes(self.positions, self.heading)


def boxes(xy: np.ndarray, heading: np.ndarray, length: float = LENGTH, width: float = WIDTH) -> np.ndarray:
    """``(N, 4, 2)`` corners of boxes centred at ``xy`` along ``heading``."""
    c, s = np.cos(heading), np.sin(heading)
    f = np.stack([c, s], axis=-1)[:, None] * (length / 2)
    r = np.stack([s, -c], axis=-1)[:, None] * (width / 2)
    sign_f = np.array([1, 1, -1, -1])[None, :, None]
    sign_r = np.array([1, -1, -1, 1])[None, :, None]
    return np.asarray(xy, float)[:, None] + sign_f * f + sign_r * r


def overlapping(a: np.ndarray, b: np.ndarray, among: bool = False) -> np.ndarray:
    """Whether convex quads ``a (N, 4, 2)`` and ``b (M, 4, 2)`` intersect, ``(N, M)`` bool: the
    separating-axis test over both boxes' edge normals (touching counts as intersecting, as
    in ``utils.are_polygons_intersecting``), on the pairs whose bounding boxes overlap.
    ``among``: ``b`` is ``a``, and a box is not tested against itself (the diagonal is False)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lo_a, hi_a, lo_b, hi_b = a.min(axis=1), a.max(axis=1), b.min(axis=1), b.max(axis=1)
    near = np.all((lo_a[:, None] <= hi_b[None]) & (lo_b[None] <= hi_a[:, None]), axis=-1)
    if among:
        np.fill_diagonal(near, False)
    i, j = np.nonzero(near)
    if len(i) == 0:
        return near
    pa, pb = a[i], b[j]  # (P, 4, 2) the candidate pairs
    edges = np.concatenate([pa[:, 1:3] - pa[:, 0:2], pb[:, 1:3] - pb[:, 0:2]], axis=1)  # two edges a box
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)  # (P, 4, 2): the four normals
    proj_a = np.einsum("pvd,pkd->pkv", pa, axes)
    proj_b = np.einsum("pvd,pkd->pkv", pb, axes)
    separated = ((proj_a.max(-1) < proj_b.min(-1)) | (proj_b.max(-1) < proj_a.min(-1))).any(-1)
    near[i, j] = ~separated
    return near
