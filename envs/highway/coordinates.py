"""Road coordinates and the sampled road surface.

``road_coordinates`` gives ``(s, lateral, signed distance)`` of a world point against the road's
centre lanes, used by the reward, the lane book-keeping and ``on_road`` alike; ``road_polygons``
samples the borders of the surface, the edge lines and the dashes from the highway-env lanes,
as world polylines the renderer fills.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane
from highway_env.road.road import RoadNetwork

from roadside.envs.highway.constants import (
    DASH_LENGTH,
    DASH_PERIOD,
    EDGE_LINE_INSET,
    MARKING_WIDTH,
    ROAD_HALF_WIDTH,
    ROAD_NODES,
)


@dataclass(frozen=True)
class RoadSection:
    """One edge of the road path, described by its centre lane, in plain numbers."""

    kind: str  # "straight" | "arc"
    s0: float  # [m] road coordinate at the section start
    length: float  # [m]
    origin: tuple[float, float]  # straight: start point; arc: centre
    u: tuple[float, float]  # straight: direction; arc: unit vector centre → start
    v: tuple[float, float]  # straight: lateral direction (left); unused for arcs
    radius: float  # [m] arcs only
    direction: int  # arcs: +1 counter-clockwise (highway "clockwise=True"), −1 otherwise
    half_width: float = ROAD_HALF_WIDTH  # [m] half the road surface's width


def road_sections(centre: list[AbstractLane], half_width: float = ROAD_HALF_WIDTH) -> list[RoadSection]:
    """The centre lanes along a → b → c → d (``geometry.centre_lanes``), with their road
    coordinate offsets."""
    sections, s0 = [], 0.0
    for lane in centre:
        length = float(lane.length)
        if type(lane) is StraightLane:
            sections.append(RoadSection(
                "straight", s0, length, (float(lane.start[0]), float(lane.start[1])),
                (float(lane.direction[0]), float(lane.direction[1])),
                (float(lane.direction_lateral[0]), float(lane.direction_lateral[1])), 0.0, 1, half_width))
        elif type(lane) is CircularLane:
            sp = float(lane.start_phase)
            sections.append(RoadSection(
                "arc", s0, length, (float(lane.center[0]), float(lane.center[1])),
                (math.cos(sp), math.sin(sp)), (0.0, 0.0), float(lane.radius),
                int(lane.direction), half_width))
        else:
            raise TypeError(f"unsupported lane type {type(lane).__name__}")
        s0 += length
    return sections


def road_coordinates(
    sections: list[RoadSection], x: float, y: float
) -> tuple[float, float, float, int]:
    """``(s, lateral, d, section)`` of a world point: road coordinate [m] (clipped to the
    road), lateral offset from the centre line [m, positive left], a signed distance to the
    road surface [m] (≤ 0 on it, a box distance per section) and the index of the section the
    point lies deepest in. The same numbers as highway-env's ``lane.local_coordinates`` on
    the centre lanes, written in scalar ``math`` (fast) with sign-symmetric arithmetic only,
    so that mirrored points on a mirrored road give identical ``s`` and negated ``lateral``.
    """
    x, y = float(x), float(y)
    best = (math.inf, 0.0, 0.0, 0)  # d, s, lateral, section
    for i, sec in enumerate(sections):
        dx = x - sec.origin[0]
        dy = y - sec.origin[1]
        if sec.kind == "straight":
            lon = dx * sec.u[0] + dy * sec.u[1]
            lat = dx * sec.v[0] + dy * sec.v[1]
        else:
            cross = sec.u[0] * dy - sec.u[1] * dx
            dot = sec.u[0] * dx + sec.u[1] * dy
            lon = sec.direction * math.atan2(cross, dot) * sec.radius
            lat = sec.direction * (sec.radius - math.hypot(dx, dy))
        d = max(abs(lat) - sec.half_width, -lon, lon - sec.length)
        if d < best[0]:
            best = (d, sec.s0 + min(max(lon, 0.0), sec.length), lat, i)
    return best[1], best[2], best[0], best[3]


def lane_offsets(network: RoadNetwork, sections: list[RoadSection]) -> list[list[float]]:
    """Per section, the lateral offset [m] of each lane id from the centre line."""
    out = []
    for (a, b), sec in zip(zip(ROAD_NODES[:-1], ROAD_NODES[1:]), sections):
        row = []
        for lane in network.graph[a][b]:
            px, py = lane.position(lane.length / 2, 0.0)
            row.append(road_coordinates([sec], px, py)[1])
        out.append(row)
    return out


def centerline(centre: list[AbstractLane], spacing: float) -> np.ndarray:
    """``(N, 2)`` points of the centre line along a → b → c → d, about ``spacing`` m apart
    (a positive number), end points included."""
    points = []
    for i, lane in enumerate(centre):
        n = max(int(math.ceil(lane.length / spacing)), 1)
        for lon in np.linspace(0.0, lane.length, n + 1)[(1 if i else 0):]:
            points.append(lane.position(float(lon), 0.0))
    return np.asarray(points, dtype=np.float64)


@dataclass(frozen=True)
class RoadPolygons:
    """The road as world polylines sampled from the highway-env lanes' ``position`` (arcs
    every ``POLYGON_STEP`` m, straight lanes at their ends), indexed by road coordinate so
    that the part near the car can be cut out cheaply."""

    s: np.ndarray  # (N,) road coordinate of each sample [m]
    sides: np.ndarray  # (6, N, 2): lateral +hw, −hw, then the edge lines' four borders
    dashes: np.ndarray  # (K, 4, 2) lane divider dashes
    dash_s: np.ndarray  # (K,) road coordinate of each dash's centre [m]


POLYGON_STEP = 2.0  # [m] a 44 m radius leaves its chord by 1 cm over 2 m


def road_polygons(centre: list[AbstractLane], dividers: list[float], half_width: float = ROAD_HALF_WIDTH,
                  step: float = POLYGON_STEP) -> RoadPolygons:
    """Sampled borders of the surface and the edge lines, and the dashes at the lateral
    offsets ``dividers``, of a → b → c → d.

    Lateral offsets are taken on the centre lane, so a mirrored network (whose lateral axis
    is flipped) gives exactly the mirrored points, left and right swapped."""
    lanes = list(centre)
    samples, s0 = [], 0.0
    for i, lane in enumerate(lanes):
        # A straight lane needs only its ends (fewer vertices: cheaper fills).
        n = 1 if type(lane) is StraightLane else max(int(math.ceil(lane.length / step)), 1)
        for lon in np.linspace(0.0, lane.length, n + 1)[(1 if i else 0):]:
            samples.append((lane, float(lon), s0 + float(lon)))
        s0 += lane.length
    hw, half = half_width, MARKING_WIDTH / 2
    edge = hw - EDGE_LINE_INSET
    lats = (hw, -hw, edge + half, edge - half, -edge - half, -edge + half)
    sides = np.array([[lane.position(lon, lat) for lane, lon, _ in samples] for lat in lats])
    dashes, dash_s, s0 = [], [], 0.0
    for lane in lanes:
        k = int(math.ceil(s0 / DASH_PERIOD))
        while k * DASH_PERIOD + DASH_LENGTH <= s0 + lane.length + 1e-9:
            lon0 = k * DASH_PERIOD - s0
            lon1 = lon0 + DASH_LENGTH
            for lat in dividers:
                dashes.append([lane.position(lon0, lat + half), lane.position(lon1, lat + half),
                               lane.position(lon1, lat - half), lane.position(lon0, lat - half)])
                dash_s.append(s0 + lon0 + DASH_LENGTH / 2)
            k += 1
        s0 += lane.length
    return RoadPolygons(np.array([smp[2] for smp in samples]), sides,
                        np.asarray(dashes, dtype=np.float64), np.asarray(dash_s, dtype=np.float64))
