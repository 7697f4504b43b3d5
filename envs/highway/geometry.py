"""The road variants as highway-env ``RoadNetwork`` graphs of ``StraightLane`` and
``CircularLane`` lanes, and the y → −y mirror of lanes, networks and poses.

``"left"`` is built once; ``"right"`` is ``mirror_network`` of it (y → −y, phases negated, arc
direction flipped), so the two are mirror images by construction. The world frame and the
angle conventions are described in ``roadside.envs.highway``.
"""

from __future__ import annotations

import math

from highway_env.road.lane import AbstractLane, CircularLane, LineType, StraightLane
from highway_env.road.road import RoadNetwork

from roadside.envs.highway.constants import (
    ARC_ANGLE,
    ARC_RADIUS,
    LANE_COUNT,
    LANE_WIDTH,
    ROAD_LENGTH,
    ROAD_NAMES,
    ROAD_NODES,
    STRAIGHT_IN,
    STRAIGHT_OUT,
)


def mirror_pose(x: float, y: float, angle: float) -> tuple[float, float, float]:
    """The pose mirrored by y → −y, in the CarRacing angle convention (``angle → −angle − π``)."""
    return float(x), -float(y), -float(angle) - math.pi


def _line_types(lane: int) -> list[int]:
    """highway-env's pattern: outer edges continuous, dividers striped, each drawn once."""
    return [
        LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
        LineType.CONTINUOUS_LINE if lane == LANE_COUNT - 1 else LineType.NONE,
    ]


def _lane_laterals() -> list[float]:
    """Lateral offsets of the lanes from the road centre [m]; positive is to the left."""
    return [(k - (LANE_COUNT - 1) / 2) * LANE_WIDTH for k in range(LANE_COUNT)]


def _straight_network() -> RoadNetwork:
    net = RoadNetwork()
    cuts = [0.0, STRAIGHT_IN, STRAIGHT_IN + ARC_RADIUS * ARC_ANGLE, ROAD_LENGTH]
    for k, lat in enumerate(_lane_laterals()):
        for i in range(3):
            net.add_lane(
                ROAD_NODES[i], ROAD_NODES[i + 1],
                StraightLane((cuts[i], lat), (cuts[i + 1], lat), width=LANE_WIDTH,
                             line_types=_line_types(k)),
            )
    return net


def _left_network() -> RoadNetwork:
    """Straight, a counter-clockwise (left) quarter circle, straight. The only bend definition."""
    net = RoadNetwork()
    cx, cy = STRAIGHT_IN, ARC_RADIUS  # the bend's centre lies to the left of the road
    exit_x = cx + ARC_RADIUS
    for k, lat in enumerate(_lane_laterals()):
        lt = _line_types(k)
        net.add_lane("a", "b", StraightLane((0.0, lat), (STRAIGHT_IN, lat), width=LANE_WIDTH,
                                            line_types=lt))
        # clockwise=True is highway-env's "phase increases", counter-clockwise with y up.
        net.add_lane("b", "c", CircularLane((cx, cy), ARC_RADIUS - lat, -math.pi / 2,
                                            -math.pi / 2 + ARC_ANGLE, clockwise=True,
                                            width=LANE_WIDTH, line_types=lt))
        net.add_lane("c", "d", StraightLane((exit_x - lat, cy), (exit_x - lat, cy + STRAIGHT_OUT),
                                            width=LANE_WIDTH, line_types=lt))
    return net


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


def build_network(road: str) -> RoadNetwork:
    """The lane network of a road variant: ``"straight"``, ``"left"`` or ``"right"``."""
    if road == "straight":
        return _straight_network()
    if road == "left":
        return _left_network()
    if road == "right":
        return mirror_network(_left_network())
    raise ValueError(f"unknown road {road!r}; accepted: {', '.join(ROAD_NAMES)}")
