"""The road variants as highway-env ``RoadNetwork`` graphs of ``StraightLane`` and
``CircularLane`` lanes, and the y → −y mirror of lanes, networks and poses.

``"left"`` is built once; ``"right"`` is ``mirror_network`` of it (y → −y, phases negated, arc
direction flipped), so the two are mirror images by construction. The world frame and the
angle conventions are described in ``roadside.envs.highway``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, LineType, StraightLane
from highway_env.road.road import RoadNetwork

from roadside.envs.highway.constants import (
    ARC_ANGLE,
    ARC_RADIUS,
    LANE_COUNT,
    LANE_WIDTH,
    ROAD_NAMES,
    ROAD_NODES,
    STRAIGHT_IN,
    STRAIGHT_OUT,
)


def mirror_pose(x: float, y: float, angle: float) -> tuple[float, float, float]:
    """The pose mirrored by y → −y, in the CarRacing angle convention (``angle → −angle − π``)."""
    return float(x), -float(y), -float(angle) - math.pi


MAX_LANES = 6  # lanes of a road at most


@dataclass(frozen=True)
class RoadShape:
    """The geometry of a road variant; the defaults are the thesis-style road every
    hand-placed scenario and shipped victim uses (3 lanes, a 50 m quarter-circle bend).

    The mined highway suites draw varied shapes (``roadside.bench.highway_mining``). A
    ``"straight"`` road of a shape is as long as the bent ones: ``straight_in`` +
    ``radius`` · ``angle`` + ``straight_out``.
    """

    lanes: int = LANE_COUNT
    radius: float = ARC_RADIUS  # [m] of the centre line in the bend
    angle: float = ARC_ANGLE  # [rad] the bend turns by this much
    straight_in: float = STRAIGHT_IN  # [m] before the bend
    straight_out: float = STRAIGHT_OUT  # [m] after the bend

    def __post_init__(self) -> None:
        lanes = self.lanes
        if not isinstance(lanes, (int, np.integer)) or isinstance(lanes, bool) or not 1 <= lanes <= MAX_LANES:
            raise ValueError(f"lanes={lanes!r} is not accepted; expected an integer in [1, {MAX_LANES}]")
        object.__setattr__(self, "lanes", int(lanes))
        for name, low, high in (("radius", self.half_width + 5.0, 1000.0), ("angle", 0.0, math.pi),
                                ("straight_in", 0.0, 1000.0), ("straight_out", 0.0, 1000.0)):
            value = getattr(self, name)
            if (not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool)
                    or not math.isfinite(value) or not low < value <= high):
                raise ValueError(f"{name}={value!r} is not accepted; expected a number in ({low:g}, {high:g}]"
                                 + (" (half the road's width + 5 m up to 1 km)" if name == "radius" else ""))
            object.__setattr__(self, name, float(value))

    @property
    def half_width(self) -> float:
        """[m] half the road surface's width."""
        return self.lanes * LANE_WIDTH / 2

    @property
    def length(self) -> float:
        """[m] the road's length (the reward pays 1000 for it); the same expression as
        ``ROAD_LENGTH``, so the default shape gives that float exactly."""
        return self.straight_in + self.radius * self.angle + self.straight_out

    def lane_laterals(self) -> list[float]:
        """Lateral offsets of the lanes' centres from the road centre [m]; positive is left."""
        return [(k - (self.lanes - 1) / 2) * LANE_WIDTH for k in range(self.lanes)]

    def divider_laterals(self) -> list[float]:
        """Lateral offsets of the dashed lane dividers [m], left to right."""
        return [(self.lanes / 2 - k) * LANE_WIDTH for k in range(1, self.lanes)]


def _line_types(lane: int, lanes: int) -> list[int]:
    """highway-env's pattern: outer edges continuous, dividers striped, each drawn once."""
    return [
        LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
        LineType.CONTINUOUS_LINE if lane == lanes - 1 else LineType.NONE,
    ]


def _straight_edges(shape: RoadShape, laterals: list[float]) -> dict:
    cuts = [0.0, shape.straight_in, shape.straight_in + shape.radius * shape.angle, shape.length]
    edges = {}
    for i in range(3):
        edges[ROAD_NODES[i], ROAD_NODES[i + 1]] = [
            StraightLane((cuts[i], lat), (cuts[i + 1], lat), width=LANE_WIDTH,
                         line_types=_line_types(k, shape.lanes))
            for k, lat in enumerate(laterals)]
    return edges


def _left_edges(shape: RoadShape, laterals: list[float]) -> dict:
    """Straight, a counter-clockwise (left) bend, straight. The only bend definition."""
    r, angle = shape.radius, shape.angle
    cx, cy = shape.straight_in, r  # the bend's centre lies to the left of the road
    end = -math.pi / 2 + angle  # the phase where the bend ends
    edges = {("a", "b"): [], ("b", "c"): [], ("c", "d"): []}
    for k, lat in enumerate(laterals):
        lt = _line_types(k, shape.lanes)
        edges["a", "b"].append(StraightLane((0.0, lat), (shape.straight_in, lat), width=LANE_WIDTH,
                                            line_types=lt))
        # clockwise=True is highway-env's "phase increases", counter-clockwise with y up.
        edges["b", "c"].append(CircularLane((cx, cy), r - lat, -math.pi / 2, end, clockwise=True,
                                            width=LANE_WIDTH, line_types=lt))
        if angle == ARC_ANGLE:  # the quarter circle exactly as the thesis-style road has it
            exit_x = cx + r
            edges["c", "d"].append(StraightLane((exit_x - lat, cy), (exit_x - lat, cy + shape.straight_out),
                                                width=LANE_WIDTH, line_types=lt))
        else:
            out = np.array([math.cos(end), math.sin(end)])  # centre → the bend's end
            direction = np.array([-out[1], out[0]])  # the heading there
            p0 = np.array([cx, cy]) + out * (r - lat)
            edges["c", "d"].append(StraightLane(p0, p0 + direction * shape.straight_out, width=LANE_WIDTH,
                                                line_types=lt))
    return edges


def _edges(road: str, shape: RoadShape, laterals: list[float]) -> dict:
    if road == "straight":
        return _straight_edges(shape, laterals)
    if road == "left":
        return _left_edges(shape, laterals)
    if road == "right":
        return {edge: [mirror_lane(lane) for lane in lanes] for edge, lanes in _left_edges(shape, laterals).items()}
    raise ValueError(f"unknown road {road!r}; accepted: {', '.join(ROAD_NAMES)}")


def mirror_lane(lane: AbstractLane) -> AbstractLane:
    """The lane mirrored by y → −y. Lateral offsets change sign, so the two line types swap."""
    line_types = [lane.line_types[1], lane.line_types[0]]
    common = dict(width=lane.width, line_types=line_types, forbidden=lane.forbidden,
                  speed_limit=lane.speed_limit, priority=lane.priority)
    if type(lane) is StraightLane:
        return StraightLane((lane.start[0], -lane.start[1]), (lane.end[0], -lane.end[1]),
                            **common)
    if type(lane) is CircularLane:
        return CircularLane((lane.center[0], -lane.center[1]), lane.radius, -lane.start_phase,
                            -lane.end_phase, clockwise=not lane.clockwise, **common)
    raise TypeError(f"cannot mirror lane type {type(lane).__name__}; "
                    "accepted: StraightLane, CircularLane")


def mirror_network(network: RoadNetwork) -> RoadNetwork:
    """The whole network mirrored by y → −y; lane k of an edge stays lane k."""
    out = RoadNetwork()
    for _from, to_dict in network.graph.items():
        for _to, lanes in to_dict.items():
            for lane in lanes:
                out.add_lane(_from, _to, mirror_lane(lane))
    return out


def build_network(road: str, shape: RoadShape | None = None) -> RoadNetwork:
    """The lane network of a road variant (``"straight"``, ``"left"`` or ``"right"``) of a
    shape (default: ``RoadShape()``)."""
    shape = RoadShape() if shape is None else shape
    net = RoadNetwork()
    for (a, b), lanes in _edges(road, shape, shape.lane_laterals()).items():
        for lane in lanes:
            net.add_lane(a, b, lane)
    return net


def centre_lanes(road: str, shape: RoadShape | None = None) -> list[AbstractLane]:
    """The road's centre line as one lane per edge a → b → c → d (lateral offset 0): the
    reference of road coordinates and drawing, also where no lane runs along the centre
    (an even number of lanes)."""
    shape = RoadShape() if shape is None else shape
    return [lanes[0] for lanes in _edges(road, shape, [0.0]).values()]


def road_quads(env) -> np.ndarray:
    """HighwayRoad's surface as convex quads ``(K, 4, 2)`` (the family's ``road_quads``):
    between consecutive samples of its left (``sides[0]``) and right (``sides[1]``) edges —
    exact on the straight stretches, chords every 2 m in the bend (``POLYGON_STEP``)."""
    sides = env.unwrapped.polygons.sides
    left, right = sides[0], sides[1]
    return np.stack([left[:-1], left[1:], right[1:], right[:-1]], axis=1)
