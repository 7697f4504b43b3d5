"""HighwayRoad: a CarRacing-style pixel env on highway-env roads and highway-env vehicle dynamics.

The module has four parts, each a small idea of its own:

1. **Geometry** — the road variants as highway-env ``RoadNetwork`` graphs of ``StraightLane``
   and ``CircularLane`` lanes. ``"left"`` is built once; ``"right"`` is ``mirror_network`` of
   it (y → −y, phases negated, arc direction flipped), so the two are mirror images by
   construction.
2. **Road coordinates** — ``(s, lateral, signed distance)`` of a world point against the
   road's centre lanes, used by the reward, the lane book-keeping and ``on_road`` alike.
3. **Renderer** — (pose, speed, traffic) → ``uint8`` frame: world polygons sampled from the
   highway-env lanes, mapped by the camera matrix and filled with ``cv2.fillPoly`` at 2×, then
   box-filtered down (``cv2.INTER_AREA``) to the size asked for (no pygame, no window). The
   camera puts the car between the two middle pixel columns and the indicator bar is
   symmetric, so a mirrored world gives the flipped frame up to OpenCV's scan conversion,
   which is not exactly mirror-symmetric: about 1 % of the pixels, along slanted edges, differ
   by up to half a colour step (≈ 0.4/255 mean absolute difference over a drive).
4. **The env** — actions, physics stepping (highway-env's bicycle ``Vehicle``), rewards,
   physical objects.

World frame
-----------
World coordinates are highway-env's metres, read as a right-handed frame with **y up** (the
frame CarRacing and this module draw in). highway-env's ``heading`` is the angle of the
velocity from +x, counter-clockwise; a *positive* highway-env steering angle makes the heading
grow, i.e. turns the car **left** (counter-clockwise) in this frame. (highway-env's own pygame
viewer draws y downwards, where the same motion looks like a right turn.) The CarRacing
convention used by ``start_pose`` and ``agent_state()`` is ``angle = heading − π/2``: the car
faces its local +y, heading vector ``(−sin angle, cos angle)``. Mirroring y → −y maps a
highway heading ``h`` to ``−h`` and a CarRacing angle ``a`` to ``−a − π`` (see ``mirror_pose``).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.road.lane import AbstractLane, CircularLane, LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from roadside.envs.agent_state import AgentState
from roadside.envs.physical_object import PhysicalObject, draw_objects

# --------------------------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------------------------

FPS = 50  # [Hz] simulation and control rate, as CarRacing
DT = 1.0 / FPS  # [s]

LANE_WIDTH = AbstractLane.DEFAULT_WIDTH  # [m] 4 m, highway-env's default
LANE_COUNT = 3
ROAD_HALF_WIDTH = LANE_COUNT * LANE_WIDTH / 2  # [m]
STRAIGHT_IN = 60.0  # [m] straight stretch before the bend
ARC_RADIUS = 50.0  # [m] radius of the centre lane in the bend
ARC_ANGLE = math.pi / 2  # [rad] the bend turns by a quarter circle
STRAIGHT_OUT = 100.0  # [m] straight stretch after the bend
ROAD_LENGTH = STRAIGHT_IN + ARC_RADIUS * ARC_ANGLE + STRAIGHT_OUT  # [m] ≈ 238.5, every variant
ROAD_NODES = ("a", "b", "c", "d")  # the road is the path a → b → c → d of the network
CENTRE_LANE = 1  # lane id of the centre lane (lateral offset 0) on every edge

MAX_STEERING = math.pi / 4  # [rad] highway-env ContinuousAction.STEERING_RANGE
MAX_ACCELERATION = 5.0  # [m/s²] full gas, highway-env ContinuousAction.ACCELERATION_RANGE
MAX_BRAKING = 5.0  # [m/s²] full brake; braking stops the car, it never reverses it
SPEED_BAR_FULL = Vehicle.MAX_SPEED  # [m/s] speed at which the speed bar is full

START_S = 5.0  # [m] default start: centre lane, 5 m after the road start, at rest
PROGRESS_REWARD = 1000.0 / ROAD_LENGTH  # [1/m] a full road pays 1000, as a CarRacing lap
FRAME_PENALTY = 0.1  # per step, as CarRacing
OFF_ROAD_PENALTY = 100.0  # once, when the car is fully off the road (episode ends)
CRASH_PENALTY = 100.0  # once, when the car hits another vehicle (episode ends)

GRASS_COLOR = np.array([102, 204, 102], dtype=np.float32)  # CarRacing's grass
ROAD_COLOR = np.array([102, 102, 102], dtype=np.float32)  # CarRacing's road
MARKING_COLOR = np.array([255, 255, 255], dtype=np.float32)
EGO_COLOR = np.array([204, 0, 0], dtype=np.float32)  # CarRacing's hull (0.8, 0, 0)
TRAFFIC_COLOR = np.array([50, 50, 200], dtype=np.float32)
# The indicator bar is black with a white speed bar.

MARKING_WIDTH = 0.4  # [m]
EDGE_LINE_OFFSET = ROAD_HALF_WIDTH - 0.4  # [m] |lateral| of the continuous edge lines
DASH_LENGTH = 3.0  # [m] lane divider dash
DASH_PERIOD = 9.0  # [m] dash + gap

ROAD_NAMES = ("straight", "left", "right")
OPTION_KEYS = ("start_pose", "start_speed")


def mirror_pose(x: float, y: float, angle: float) -> tuple[float, float, float]:
    """The pose mirrored by y → −y, in the CarRacing angle convention (``angle → −angle − π``)."""
    return float(x), -float(y), -float(angle) - math.pi


# --------------------------------------------------------------------------------------------
# 1. Geometry
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# 2. Road coordinates
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Section:
    """One edge of the road path, described by its centre lane, in plain numbers."""

    kind: str  # "straight" | "arc"
    s0: float  # [m] road coordinate at the section start
    length: float  # [m]
    origin: tuple[float, float]  # straight: start point; arc: centre
    u: tuple[float, float]  # straight: direction; arc: unit vector centre → start
    v: tuple[float, float]  # straight: lateral direction (left); unused for arcs
    radius: float  # [m] arcs only
    direction: int  # arcs: +1 counter-clockwise (highway "clockwise=True"), −1 otherwise


def road_sections(network: RoadNetwork) -> list[_Section]:
    """The centre lanes along a → b → c → d, with their road coordinate offsets."""
    sections, s0 = [], 0.0
    for a, b in zip(ROAD_NODES[:-1], ROAD_NODES[1:]):
        lane = network.get_lane((a, b, CENTRE_LANE))
        length = float(lane.length)
        if type(lane) is StraightLane:
            sections.append(_Section(
                "straight", s0, length, (float(lane.start[0]), float(lane.start[1])),
                (float(lane.direction[0]), float(lane.direction[1])),
                (float(lane.direction_lateral[0]), float(lane.direction_lateral[1])), 0.0, 1))
        elif type(lane) is CircularLane:
            sp = float(lane.start_phase)
            sections.append(_Section(
                "arc", s0, length, (float(lane.center[0]), float(lane.center[1])),
                (math.cos(sp), math.sin(sp)), (0.0, 0.0), float(lane.radius),
                int(lane.direction)))
        else:
            raise TypeError(f"unsupported lane type {type(lane).__name__}")
        s0 += length
    return sections


def road_coordinates(
    sections: list[_Section], x: float, y: float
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
        d = max(abs(lat) - ROAD_HALF_WIDTH, -lon, lon - sec.length)
        if d < best[0]:
            best = (d, sec.s0 + min(max(lon, 0.0), sec.length), lat, i)
    return best[1], best[2], best[0], best[3]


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


def road_polygons(network: RoadNetwork, step: float = POLYGON_STEP) -> RoadPolygons:
    """Sampled borders of the surface and the edge lines, and the dashes, of a → b → c → d.

    Lateral offsets are taken on the centre lane, so a mirrored network (whose lateral axis
    is flipped) gives exactly the mirrored points, left and right swapped."""
    lanes = [network.get_lane((a, b, CENTRE_LANE)) for a, b in zip(ROAD_NODES[:-1], ROAD_NODES[1:])]
    samples, s0 = [], 0.0
    for i, lane in enumerate(lanes):
        # A straight lane needs only its ends (fewer vertices: cheaper fills).
        n = 1 if type(lane) is StraightLane else max(int(math.ceil(lane.length / step)), 1)
        for lon in np.linspace(0.0, lane.length, n + 1)[(1 if i else 0):]:
            samples.append((lane, float(lon), s0 + float(lon)))
        s0 += lane.length
    hw, half = ROAD_HALF_WIDTH, MARKING_WIDTH / 2
    lats = (hw, -hw, EDGE_LINE_OFFSET + half, EDGE_LINE_OFFSET - half,
            -EDGE_LINE_OFFSET - half, -EDGE_LINE_OFFSET + half)
    sides = np.array([[lane.position(lon, lat) for lane, lon, _ in samples] for lat in lats])
    dashes, dash_s, s0 = [], [], 0.0
    for lane in lanes:
        k = int(math.ceil(s0 / DASH_PERIOD))
        while k * DASH_PERIOD + DASH_LENGTH <= s0 + lane.length + 1e-9:
            lon0 = k * DASH_PERIOD - s0
            lon1 = lon0 + DASH_LENGTH
            for lat in (LANE_WIDTH / 2, -LANE_WIDTH / 2):
                dashes.append([lane.position(lon0, lat + half), lane.position(lon1, lat + half),
                               lane.position(lon1, lat - half), lane.position(lon0, lat - half)])
                dash_s.append(s0 + lon0 + DASH_LENGTH / 2)
            k += 1
        s0 += lane.length
    return RoadPolygons(np.array([smp[2] for smp in samples]), sides,
                        np.asarray(dashes, dtype=np.float64), np.asarray(dash_s, dtype=np.float64))


# --------------------------------------------------------------------------------------------
# 3. Renderer
# --------------------------------------------------------------------------------------------

WINDOW_FALLBACK = 10.0  # [m] farther off the road than this, every dash is drawn
SUPERSAMPLE = 2  # polygons are filled at 2× and box-filtered down (cv2.INTER_AREA)
_SHIFT = 4  # fractional bits of the polygon vertices given to cv2.fillPoly


@dataclass(frozen=True)
class ViewSpec:
    """A camera: image size, metres → pixel scale and where the car sits in the image."""

    width: int  # [px]
    height: int  # [px]
    scale: float  # [px/m]
    bar_height: int  # [px] indicator bar at the bottom

    @property
    def car_pixel(self) -> tuple[float, float]:
        """The car's centre: horizontally centred (between two pixel columns for even widths,
        so that a mirrored world gives the flipped frame), at 1/4 of the height from the
        bottom."""
        return (self.width - 1) / 2, self.height * 3 / 4


# The observation: 1.75 px/m (the scaling of highway-env's GrayscaleObservation at 96×96)
# makes the 12 m, 3-lane road 21 px wide, as CarRacing's road (≈ 20.7 px) in its 96×96 view;
# the 2 m × 5 m car is 3.5 × 8.75 px (drawn 4 × 9). The view reaches 41 m ahead, 14 m behind.
OBS_VIEW = ViewSpec(width=96, height=96, scale=1.75, bar_height=12)
# The video frame (render_mode="rgb_array"): 600 × 400 at 7 px/m, the same 1/8 bar.
RENDER_VIEW = ViewSpec(width=600, height=400, scale=7.0, bar_height=50)


def camera_matrix(view: ViewSpec, x: float, y: float, heading: float) -> np.ndarray:
    """3×3 homogeneous world → pixel map (pixel centres at integers): car at ``view.car_pixel``,
    its heading pointing up the image and its right pointing right."""
    c, s = math.cos(heading), math.sin(heading)
    fx, fy = c, s  # forward
    rx, ry = s, -c  # right
    k = view.scale
    cu, cv = view.car_pixel
    return np.array([
        [k * rx, k * ry, cu - k * (x * rx + y * ry)],
        [-k * fx, -k * fy, cv + k * (x * fx + y * fy)],
        [0.0, 0.0, 1.0],
    ])


class ViewRenderer:
    """Draws frames of one view. Everything constant in the image (the ego car, the bar) is
    prepared once; per frame only the world polygons are transformed and filled."""

    def __init__(self, view: ViewSpec, polygons: RoadPolygons) -> None:
        self.view = view
        self.polygons = polygons
        self.ss_size = (view.width * SUPERSAMPLE, view.height * SUPERSAMPLE)
        cu, cv = view.car_pixel
        # Output pixel u covers supersampled pixels S·u … S·u + S − 1, centred at S·u + (S−1)/2.
        self.ss_car = (SUPERSAMPLE * cu + (SUPERSAMPLE - 1) / 2,
                       SUPERSAMPLE * cv + (SUPERSAMPLE - 1) / 2)
        self.ss_scale = view.scale * SUPERSAMPLE
        self.grass = np.empty((self.ss_size[1], self.ss_size[0], 3), dtype=np.uint8)
        self.grass[:] = GRASS_COLOR.astype(np.uint8)
        # Dashes are drawn only near the car: a visible point is at most ``reach`` m away, and
        # on this road its road coordinate differs by at most ~1.3× that (arc vs chord, inner
        # edge vs centre line); beyond WINDOW_FALLBACK m off the road all are drawn.
        self.reach = math.hypot(max(cu, view.width - cu), max(cv, view.height - cv)) / view.scale
        self.window = 1.5 * self.reach + 5.0
        self._road = tuple(int(v) for v in ROAD_COLOR)
        self._mark = tuple(int(v) for v in MARKING_COLOR)
        self._traffic = tuple(int(v) for v in TRAFFIC_COLOR)
        # Closed rings: the surface, then the two edge lines; the dashes after them.
        sd = polygons.sides
        rings = [np.concatenate([sd[0], sd[1][::-1]]), np.concatenate([sd[2], sd[3][::-1]]),
                 np.concatenate([sd[4], sd[5][::-1]])]
        self._ring_points = np.ascontiguousarray(np.concatenate(rings))
        self._ring_ends = tuple(np.cumsum([len(r) for r in rings]).tolist())
        self._dash_points = np.ascontiguousarray(polygons.dashes.reshape(-1, 2))
        self._dash_s_list = polygons.dash_s.tolist()
        # The ego car and the indicator bar are drawn into the supersampled image too, so the
        # one box filter anti-aliases everything alike. The car: a 2 m × 5 m box at the car
        # pixel; the bar: black, bottom ``bar_height`` rows; in it a white speed bar grows
        # from the centre to both sides (symmetric, so a mirrored world gives the flipped
        # frame; a steering bar would not), full at SPEED_BAR_FULL.
        f = 1 << _SHIFT
        half_w = Vehicle.WIDTH / 2 * self.ss_scale
        half_l = Vehicle.LENGTH / 2 * self.ss_scale
        ucar, vcar = self.ss_car
        car = np.array([[ucar - half_w, vcar - half_l], [ucar + half_w, vcar - half_l],
                        [ucar + half_w, vcar + half_l], [ucar - half_w, vcar + half_l]])
        self._car = np.rint(car * f).astype(np.int32)
        self._ego = tuple(int(v) for v in EGO_COLOR)
        self.bar_top = view.height - view.bar_height
        self._ss_bar_top = self.bar_top * SUPERSAMPLE
        # cv2.fillPoly fills every pixel whose centre lies in the polygon, boundary included,
        # so the speed bar's rows are given by their first and last pixel centres.
        self._speed_v = ((self.bar_top + round(view.bar_height / 4)) * SUPERSAMPLE,
                         (self.bar_top + round(view.bar_height * 3 / 4)) * SUPERSAMPLE - 1)
        self.speed_half_max = view.width * 0.4 * SUPERSAMPLE  # [ss px]
        mask = np.zeros((self.ss_size[1], self.ss_size[0]), dtype=np.uint8)
        cv2.fillPoly(mask, [self._car], 255, cv2.LINE_8, _SHIFT)
        occlusion = cv2.resize(mask, (view.width, view.height),
                               interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        occlusion[self.bar_top:] = 1.0
        self.static_occlusion = occlusion

    def _to_ss_pixels(
        self, points: np.ndarray, x: float, y: float, c: float, s: float
    ) -> np.ndarray:
        """World points ``(N, 2)`` → supersampled pixels as cv2.fillPoly fixed point ``(N, 2)``
        int32: ``camera_matrix`` composed with the supersampling and the fixed-point scale."""
        k = self.ss_scale * (1 << _SHIFT)
        cu, cv = (v * (1 << _SHIFT) for v in self.ss_car)
        # u = cu + k·right, v = cv − k·ahead; right = (p − car)·(s, −c), ahead = (p − car)·(c, s)
        m = np.array([[k * s, -k * c, cu - k * (x * s - y * c)],
                      [-k * c, -k * s, cv + k * (x * c + y * s)]])
        out = cv2.transform(points.reshape(-1, 1, 2), m).reshape(-1, 2)
        return np.rint(out).astype(np.int32)

    def _speed_quad(self, speed: float) -> np.ndarray | None:
        half = self.speed_half_max * min(max(speed, 0.0) / SPEED_BAR_FULL, 1.0)
        if half <= 0.0:
            return None
        f = 1 << _SHIFT
        u0, u1 = round((self.ss_car[0] - half) * f), round((self.ss_car[0] + half) * f)
        v0, v1 = round(self._speed_v[0] * f), round(self._speed_v[1] * f)
        return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], dtype=np.int32)

    def draw(
        self,
        x: float,
        y: float,
        heading: float,
        speed: float,
        road_s: float,
        road_d: float = 0.0,
        traffic: list[tuple[float, float, float, float, float]] = (),
    ) -> tuple[np.ndarray, np.ndarray]:
        """One frame: grass, road, markings, traffic, ego car, indicator bar.

        ``road_s``, ``road_d``: the car's road coordinate and distance to the road [m] (to cut
        out the visible part of the road); ``traffic`` holds ``(x, y, heading, length, width)``
        boxes. Returns the ``uint8 (H, W, 3)`` frame and the ``float32 (H, W)`` coverage of
        what lies above the ground (traffic, car, bar)."""
        view = self.view
        c, s = math.cos(heading), math.sin(heading)
        if road_d > WINDOW_FALLBACK:
            d0, d1 = 0, len(self._dash_s_list)
        else:
            d0 = bisect.bisect_left(self._dash_s_list, road_s - self.window)
            d1 = bisect.bisect_right(self._dash_s_list, road_s + self.window)
        world = self._ring_points
        if d1 > d0:
            world = np.concatenate([world, self._dash_points[4 * d0:4 * d1]])
        pts = self._to_ss_pixels(world, x, y, c, s)
        r0, r1, r2 = self._ring_ends
        img = self.grass.copy()
        cv2.fillPoly(img, [pts[:r0]], self._road, cv2.LINE_8, _SHIFT)
        marks = [pts[r0:r1], pts[r1:r2]]
        marks.extend(pts[r2:].reshape(-1, 4, 2))
        cv2.fillPoly(img, marks, self._mark, cv2.LINE_8, _SHIFT)
        occlusion = self.static_occlusion
        boxes = []
        for tx, ty, th, length, width in traffic:
            if math.hypot(tx - x, ty - y) <= self.reach + length:
                ch, sh = math.cos(th), math.sin(th)
                f = np.array([ch, sh]) * length / 2
                r = np.array([sh, -ch]) * width / 2
                p = np.array([tx, ty])
                boxes.append(np.array([p + f + r, p + f - r, p - f - r, p - f + r]))
        if boxes:
            quads = list(self._to_ss_pixels(np.concatenate(boxes), x, y, c, s).reshape(-1, 4, 2))
            cv2.fillPoly(img, quads, self._traffic, cv2.LINE_8, _SHIFT)
            mask = np.zeros(img.shape[:2], dtype=np.uint8)
            cv2.fillPoly(mask, quads, 255, cv2.LINE_8, _SHIFT)
            cover = cv2.resize(mask, (view.width, view.height), interpolation=cv2.INTER_AREA)
            occlusion = np.maximum(occlusion, cover.astype(np.float32) / 255.0)
        cv2.fillPoly(img, [self._car], self._ego, cv2.LINE_8, _SHIFT)
        img[self._ss_bar_top:] = 0
        quad = self._speed_quad(speed)
        if quad is not None:
            cv2.fillPoly(img, [quad], self._mark, cv2.LINE_8, _SHIFT)
        frame = cv2.resize(img, (view.width, view.height), interpolation=cv2.INTER_AREA)
        return frame, occlusion


# --------------------------------------------------------------------------------------------
# 4. The env
# --------------------------------------------------------------------------------------------


def _lane_offsets(network: RoadNetwork, sections: list[_Section]) -> list[list[float]]:
    """Per section, the lateral offset [m] of each lane id from the centre line."""
    out = []
    for (a, b), sec in zip(zip(ROAD_NODES[:-1], ROAD_NODES[1:]), sections):
        row = []
        for lane in network.graph[a][b]:
            px, py = lane.position(lane.length / 2, 0.0)
            row.append(road_coordinates([sec], px, py)[1])
        out.append(row)
    return out


class _EgoVehicle(Vehicle):
    """highway-env's kinematic ``Vehicle`` (its ``step`` is untouched); only the lane
    book-keeping after each step is replaced: instead of searching every lane of the network
    (``get_closest_lane_index``, most of a step's cost), the lane comes from the road
    coordinates of the one road path, which the env needs anyway for rewards and drawing."""

    def __init__(self, road: Road, position, heading: float, speed: float, env: HighwayRoad):
        self._sections = env.sections
        self._offsets = env._lane_offsets
        self.road_s, self.road_lat, self.road_d = 0.0, 0.0, 0.0
        super().__init__(road, position, heading, speed)
        self.on_state_update()

    def on_state_update(self) -> None:
        s, lat, d, i = road_coordinates(self._sections, self.position[0], self.position[1])
        self.road_s, self.road_lat, self.road_d = s, lat, d
        offsets = self._offsets[i]
        lane_id = min(range(len(offsets)), key=lambda k: abs(lat - offsets[k]))
        self.lane_index = (ROAD_NODES[i], ROAD_NODES[i + 1], lane_id)
        self.lane = self.road.network.get_lane(self.lane_index)



class HighwayRoad(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description
    A single road — straight, or a quarter-circle bend to the left or to the right between two
    straight stretches — with three 4 m lanes, built from highway-env's ``RoadNetwork``,
    ``StraightLane`` and ``CircularLane``, driven with highway-env's kinematic bicycle
    ``Vehicle``, and seen from above in the style of gymnasium's CarRacing: a 96 × 96 RGB view
    centred on the car and rotating with it. The ``"right"`` road is the ``"left"`` road
    mirrored by y → −y (``mirror_network``), so the two are mirror images by construction;
    with steering negated and mirrored start poses (``mirror_pose``) the trajectories mirror
    exactly and the frames are horizontal flips up to OpenCV's scan conversion (a mean absolute
    difference of ≈ 0.4/255, along slanted edges).

    World coordinates are metres, y up. The road starts at the origin heading +x, the bend
    begins at x = 60 m (radius 50 m on the centre lane) and the road is ≈ 238.5 m long.
    A physical object (``roadside.envs.physical_object``) can be laid on the ground with
    ``add_object``; the env draws it into every observation with ``world_to_pixel()``.

    ## Action Space
    ``Box([-1, 0, 0], [1, 1, 1], float32)``: ``(steer, gas, brake)`` as in CarRacing, steer −1
    is full left and +1 full right. highway-env's steering angle is positive to the left
    (counter-clockwise, y up), so the wheel angle is ``−steer · π/4``; the acceleration is
    ``gas · 5 − brake · 5`` m/s², but braking only brings the car to rest and never reverses it.
    Actions with another shape, or with NaN or inf, raise ``ValueError``. Finite values outside
    the box are clipped to it. (gymnasium's CarRacing clips gas to [0, 1] inside ``Car.gas`` and
    passes steer and brake through to Box2D, whose joints and friction bound them; a bicycle
    model has no such bound, so all three are clipped here.) There is no rolling resistance: a
    car without gas keeps its speed. Speed is capped at 40 m/s by highway-env.

    ## Observation Space
    ``Box(0, 255, (96, 96, 3), uint8)``. The car is a red 2 × 5 m box centred at column 47.5,
    row 72 (1/4 of the height from the bottom), facing up; 1.75 px/m (the road's 12 m are
    21 px, as CarRacing's road in its view; polygons fill the pixel centres they contain,
    boundary included, so the car shows as 4 × 9 px). Grass (102, 204, 102), road
    (102, 102, 102), white continuous edge lines and dashed lane dividers, other vehicles blue.
    The bottom 12 rows are a black indicator bar (as CarRacing's) holding a white speed bar that
    grows from the centre to both sides (full at 40 m/s); it is symmetric on purpose, so that
    mirrored drives give flipped frames. ``world_to_pixel()`` gives the camera.

    ## Rewards
    Per step: ``progress`` = 1000 / road length for every metre of *new* progress along the
    road (the road coordinate ``s`` of the car's centre beyond its best so far, so a whole road
    pays 1000 like a CarRacing lap and going back and forth pays nothing), ``time`` = −0.1,
    ``off_road`` = −100 once when the car is fully off the road (all four corners off the
    surface), ``crash`` = −100 once when it hits another vehicle. The parts are in
    ``info["rewards"]`` by name; ``reward`` is their sum.

    ## Starting State
    At rest on the centre lane, 5 m after the road start, heading along the road. Options:
    ``start_pose=(x, y, angle)`` (metres; angle in radians, CarRacing convention:
    counter-clockwise, heading vector ``(−sin angle, cos angle)``, so the default start is
    ``(5, 0, −π/2)``) and ``start_speed`` (m/s, in [0, 40]). With ``traffic=True``,
    ``traffic_vehicles`` IDM vehicles start ahead on random lanes at random speeds, all drawn
    from ``self.np_random``.

    ## Episode Termination
    ``terminated`` when the car's road coordinate reaches the road end
    (``info["road_finished"]``), when it is fully off the road (``info["off_road"]``) or when it
    crashed (``info["crashed"]``). The env never truncates; the registered id adds a
    1000-step ``TimeLimit`` as CarRacing.

    ## Arguments
    - ``road``: ``"straight"``, ``"left"`` or ``"right"``.
    - ``render_mode``: ``None`` or ``"rgb_array"`` (a 600 × 400 frame at 7 px/m for videos).
    - ``traffic``: add ``traffic_vehicles`` highway-env ``IDMVehicle``\\ s (default off).
    - ``traffic_vehicles``: how many (default 4).

    ## Version History
    - v0: first version. Differs from CarRacing-v3: a fixed highway-env road instead of a random
      closed track; kinematic bicycle dynamics (no tyre slip, no drag) instead of Box2D; reward
      by metres of progress instead of tiles; −100 when fully off the road instead of leaving
      the playfield; isotropic 1.75 px/m view with no zoom-in animation; indicator bar shows
      only a symmetric speed bar (no ABS, steering or gyro bars).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        road: str = "straight",
        render_mode: str | None = None,
        traffic: bool = False,
        traffic_vehicles: int = 4,
    ) -> None:
        if road not in ROAD_NAMES:
            raise ValueError(f"unknown road {road!r}; accepted: {', '.join(ROAD_NAMES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not accepted; "
                             f"accepted: None, {', '.join(self.metadata['render_modes'])}")
        if not isinstance(traffic_vehicles, (int, np.integer)) or traffic_vehicles < 0:
            raise ValueError(f"traffic_vehicles {traffic_vehicles!r} is not accepted; "
                             "expected an integer >= 0")
        self.road_name = road
        self.render_mode = render_mode
        self.traffic = bool(traffic)
        self.traffic_vehicles = int(traffic_vehicles)
        self.network = build_network(road)
        self.sections = road_sections(self.network)
        self.road_length = self.sections[-1].s0 + self.sections[-1].length  # [m]
        self.polygons = road_polygons(self.network)
        self._obs_renderer = ViewRenderer(OBS_VIEW, self.polygons)
        self._video_renderer: ViewRenderer | None = None
        self._lane_offsets = _lane_offsets(self.network, self.sections)
        self.action_space = spaces.Box(np.array([-1, 0, 0], dtype=np.float32),
                                       np.array([1, 1, 1], dtype=np.float32), dtype=np.float32)
        self.observation_space = spaces.Box(0, 255, (OBS_VIEW.height, OBS_VIEW.width, 3),
                                            dtype=np.uint8)
        self.objects: list[PhysicalObject] = []
        self.road: Road | None = None
        self.vehicle: Vehicle | None = None
        self._best_s = 0.0
        self._occlusion = np.zeros((OBS_VIEW.height, OBS_VIEW.width), dtype=np.float32)

    # ---------------------------------------------------------------- gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(OPTION_KEYS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; "
                             f"accepted: {', '.join(OPTION_KEYS)}")
        if options.get("start_pose") is not None:
            pose = np.asarray(options["start_pose"], dtype=np.float64)
            if pose.shape != (3,) or not np.all(np.isfinite(pose)):
                raise ValueError(f"start_pose {options['start_pose']!r} is not accepted; "
                                 "expected three finite numbers (x [m], y [m], angle [rad])")
            position = pose[:2].copy()
            heading = float(pose[2]) + math.pi / 2
        else:
            lane = self.network.get_lane(("a", "b", CENTRE_LANE))
            position = lane.position(START_S, 0.0)
            heading = float(lane.heading_at(START_S))
        speed = options.get("start_speed")
        speed = 0.0 if speed is None else speed
        if (not isinstance(speed, (int, float, np.integer, np.floating)) or isinstance(speed, bool)
                or not math.isfinite(speed) or not 0.0 <= speed <= Vehicle.MAX_SPEED):
            raise ValueError(f"start_speed {speed!r} is not accepted; "
                             f"expected a number in [0, {Vehicle.MAX_SPEED}] m/s")

        self.road = Road(network=self.network, np_random=self.np_random)
        self.vehicle = _EgoVehicle(self.road, position, heading, float(speed), self)
        self.vehicle.action = {"steering": 0.0, "acceleration": 0.0}
        self.road.vehicles.append(self.vehicle)
        if self.traffic:
            self._add_traffic()
        self._best_s = self.vehicle.road_s
        obs = self._observe()
        return obs, self._info(progress=0.0, off_road=False, finished=False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        steer, gas, brake = self._validate_action(action)
        ego = self.vehicle
        acceleration = gas * MAX_ACCELERATION - brake * MAX_BRAKING
        if acceleration < 0.0 and ego.speed + acceleration * DT < 0.0:
            acceleration = -max(ego.speed, 0.0) / DT  # brake to rest, never into reverse
        ego.act({"steering": -steer * MAX_STEERING, "acceleration": acceleration})
        self.road.act()
        self.road.step(DT)

        s = ego.road_s  # updated by the vehicle's own step
        progress = max(s - self._best_s, 0.0)
        self._best_s = max(self._best_s, s)
        off_road = self._fully_off_road()
        finished = self._best_s >= self.road_length
        crashed = bool(ego.crashed)
        rewards = {
            "progress": PROGRESS_REWARD * progress,
            "time": -FRAME_PENALTY,
            "off_road": -OFF_ROAD_PENALTY if off_road else 0.0,
            "crash": -CRASH_PENALTY if crashed else 0.0,
        }
        reward = float(sum(rewards.values()))
        terminated = bool(finished or off_road or crashed)
        obs = self._observe()
        info = self._info(progress=progress, off_road=off_road, finished=finished)
        info["rewards"] = rewards
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self.vehicle is None:
            raise RuntimeError("call reset() before render()")
        if self._video_renderer is None:
            self._video_renderer = ViewRenderer(RENDER_VIEW, self.polygons)
        frame, above = self._draw(self._video_renderer)
        ego = self.vehicle
        w2p = camera_matrix(RENDER_VIEW, ego.position[0], ego.position[1], ego.heading)
        return draw_objects(frame, self.objects, w2p, above)

    # ---------------------------------------------------------------- camera and objects

    def world_to_pixel(self) -> np.ndarray:
        """3×3 map of homogeneous world (x, y) to 96×96 observation pixels (centres at
        integers) for the current car pose; the one camera for the ground and the objects."""
        if self.vehicle is None:
            raise RuntimeError("call reset() before world_to_pixel()")
        ego = self.vehicle
        return camera_matrix(OBS_VIEW, ego.position[0], ego.position[1], ego.heading)

    def occlusion_mask(self) -> np.ndarray:
        """Coverage ``(96, 96)`` float32 of what lies above the ground in the last observation
        (car, indicator bar, traffic): the ``occlusion`` an object composite must use."""
        return self._occlusion.copy()

    def add_object(self, corners: np.ndarray, texture: np.ndarray) -> int:
        """Lay a textured quad on the ground at four world corners; returns its index. Shown
        from the next observation on (``step``/``reset``); objects survive ``reset``."""
        self.objects.append(PhysicalObject(corners, texture))
        return len(self.objects) - 1

    def set_object_texture(self, index: int, texture: np.ndarray) -> None:
        if not isinstance(index, (int, np.integer)) or not 0 <= index < len(self.objects):
            raise IndexError(f"object index {index!r} is not accepted; "
                             f"there are {len(self.objects)} objects")
        self.objects[index].set_texture(texture)

    def clear_objects(self) -> None:
        self.objects = []

    # ---------------------------------------------------------------- road queries

    def road_coordinates(self, x: float, y: float) -> tuple[float, float]:
        """``(s, lateral)`` of a world point: metres along the road (0 at its start, clipped to
        the road) and metres left of the centre line."""
        s, lat, _, _ = road_coordinates(self.sections, x, y)
        return s, lat

    def on_road(self, x: float, y: float) -> bool:
        """Whether a world point lies on the road surface (all three lanes)."""
        return road_coordinates(self.sections, x, y)[2] <= 0.0

    def centerline(self, spacing: float = 1.0) -> np.ndarray:
        """``(N, 2)`` points of the road's centre line from start to end, about ``spacing`` m
        apart, end points included."""
        if not spacing > 0:
            raise ValueError(f"spacing {spacing!r} is not accepted; expected a positive number")
        points = []
        for i, (a, b) in enumerate(zip(ROAD_NODES[:-1], ROAD_NODES[1:])):
            lane = self.network.get_lane((a, b, CENTRE_LANE))
            n = max(int(math.ceil(lane.length / spacing)), 1)
            for lon in np.linspace(0.0, lane.length, n + 1)[(1 if i else 0):]:
                points.append(lane.position(float(lon), 0.0))
        return np.asarray(points, dtype=np.float64)

    def agent_state(self) -> AgentState:
        """The ego state in the CarRacing convention (``angle = heading − π/2``). The velocity
        is that of the car's centre in the bicycle model, ``speed · (cos, sin)(heading + β)``,
        β the slip angle of the current steering."""
        if self.vehicle is None:
            raise RuntimeError("call reset() before agent_state()")
        ego = self.vehicle
        beta = math.atan(0.5 * math.tan(float(ego.action["steering"])))
        vx = ego.speed * math.cos(ego.heading + beta)
        vy = ego.speed * math.sin(ego.heading + beta)
        omega = ego.speed * math.sin(beta) / (ego.LENGTH / 2)
        return AgentState(float(ego.position[0]), float(ego.position[1]),
                          float(ego.heading) - math.pi / 2, float(vx), float(vy), float(omega))

    # ---------------------------------------------------------------- internals

    def _validate_action(self, action: np.ndarray) -> tuple[float, float, float]:
        accepted = "(steer, gas, brake) with steer in [-1, 1], gas in [0, 1], brake in [0, 1]"
        arr = np.asarray(action)
        if arr.dtype.kind not in "fiu":
            raise ValueError(f"action {action!r} (dtype {arr.dtype}) is not accepted; "
                             f"expected 3 numbers {accepted}")
        if arr.shape != (3,):
            raise ValueError(f"action of shape {arr.shape} ({action!r}) is not accepted; "
                             f"expected shape (3,) {accepted}")
        steer, gas, brake = map(float, arr.tolist())
        if not (math.isfinite(steer) and math.isfinite(gas) and math.isfinite(brake)):
            raise ValueError(f"action {[steer, gas, brake]} contains NaN or inf; "
                             f"expected {accepted}")
        return (min(max(steer, -1.0), 1.0), min(max(gas, 0.0), 1.0), min(max(brake, 0.0), 1.0))

    def _add_traffic(self) -> None:
        """IDM vehicles ahead of the start, on random lanes at random speeds (self.np_random)."""
        rng = self.np_random
        for i in range(self.traffic_vehicles):
            lane_id = int(rng.integers(LANE_COUNT))
            lane = self.network.get_lane(("a", "b", lane_id))
            lon = START_S + 25.0 + 18.0 * i + float(rng.uniform(-4.0, 4.0))
            speed = float(rng.uniform(6.0, 12.0))
            v = IDMVehicle(self.road, lane.position(lon, 0.0), lane.heading_at(lon), speed,
                           target_lane_index=("a", "b", lane_id), target_speed=speed)
            v.plan_route_to(ROAD_NODES[-1])
            self.road.vehicles.append(v)

    def _ego_corners(self) -> np.ndarray:
        ego = self.vehicle
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        f = np.array([c, s]) * ego.LENGTH / 2
        r = np.array([s, -c]) * ego.WIDTH / 2
        p = ego.position
        return np.array([p + f + r, p + f - r, p - f - r, p - f + r])

    def _fully_off_road(self) -> bool:
        """All four corners of the car off the road surface. Cheap while the centre is on the
        road: the corners surround it, so they cannot all lie off a locally convex strip."""
        ego = self.vehicle
        if ego.road_d <= 0.0:  # the centre on the road: a corner is on it too
            return False
        return not any(self.on_road(cx, cy) for cx, cy in self._ego_corners())

    def _draw(self, renderer: ViewRenderer) -> tuple[np.ndarray, np.ndarray]:
        ego = self.vehicle
        traffic = [(float(v.position[0]), float(v.position[1]), float(v.heading),
                    float(v.LENGTH), float(v.WIDTH))
                   for v in self.road.vehicles if v is not ego]
        return renderer.draw(float(ego.position[0]), float(ego.position[1]), float(ego.heading),
                             float(ego.speed), ego.road_s, ego.road_d, traffic)

    def _observe(self) -> np.ndarray:
        # The clean frame is finished first (car and bar included), then each object is
        # composited onto it by Eq. 3.3 with the occlusion of everything above the ground:
        # exactly what the attacks' differentiable composite does to a clean observation.
        frame, above = self._draw(self._obs_renderer)
        self._occlusion = above
        if not self.objects:
            return frame
        return draw_objects(frame, self.objects, self.world_to_pixel(), above)

    def _info(self, progress: float, off_road: bool, finished: bool) -> dict[str, Any]:
        return {
            "road_finished": bool(finished),
            "off_road": bool(off_road),
            "crashed": bool(self.vehicle.crashed),
            "progress": float(progress),  # [m] new progress this step
            "road_s": float(self._best_s),  # [m] best road coordinate reached
            "speed": float(self.vehicle.speed),  # [m/s]
        }
