"""HighwayRoad: a CarRacing-style pixel env on highway-env roads and highway-env vehicle dynamics.

The module has four parts, each a small idea of its own:

1. **Geometry** — the road variants as highway-env ``RoadNetwork`` graphs of ``StraightLane``
   and ``CircularLane`` lanes. ``"left"`` is built once; ``"right"`` is ``mirror_network`` of
   it (y → −y, phases negated, arc direction flipped), so the two are mirror images by
   construction.
2. **Road coordinates** — a vectorised ``(s, lateral, signed distance)`` of world points
   against the road's centre lanes, used by the renderer, the reward and ``on_road`` alike.
3. **Renderer** — a pure function of (pose, speed, traffic) → ``uint8`` frame, drawn with
   numpy as an anti-aliased signed-distance image at the size asked for (no pygame, no
   window, no large surface shrunk down). Every pixel is computed from its own world point,
   so a mirrored world gives an exactly flipped frame.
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

import math
from dataclasses import dataclass
from typing import Any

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
BAR_COLOR = np.array([0, 0, 0], dtype=np.float32)
SPEED_COLOR = np.array([255, 255, 255], dtype=np.float32)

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
    """One edge of the road path, described by its centre lane, in vectorisable numbers."""

    kind: str  # "straight" | "arc"
    s0: float  # [m] road coordinate at the section start
    length: float  # [m]
    origin: tuple[float, float]  # straight: start point; arc: centre
    u: tuple[float, float]  # straight: direction; arc: unit vector centre → start
    v: tuple[float, float]  # straight: lateral direction (left); unused for arcs
    radius: float  # [m] arcs only
    direction: int  # arcs: +1 counter-clockwise (highway "clockwise=True"), −1 otherwise
    bound_centre: tuple[float, float]  # a circle holding the centre line, for culling
    bound_radius: float


def road_sections(network: RoadNetwork) -> list[_Section]:
    """The centre lanes along a → b → c → d, with their road coordinate offsets."""
    sections, s0 = [], 0.0
    for a, b in zip(ROAD_NODES[:-1], ROAD_NODES[1:]):
        lane = network.get_lane((a, b, CENTRE_LANE))
        length = float(lane.length)
        p0, p1 = lane.position(0.0, 0.0), lane.position(length, 0.0)
        mid = lane.position(length / 2, 0.0)
        bound_radius = max(float(np.hypot(*(p0 - mid))), float(np.hypot(*(p1 - mid))))
        bc = (float(mid[0]), float(mid[1]))
        if type(lane) is StraightLane:
            sections.append(_Section(
                "straight", s0, length, (float(lane.start[0]), float(lane.start[1])),
                (float(lane.direction[0]), float(lane.direction[1])),
                (float(lane.direction_lateral[0]), float(lane.direction_lateral[1])),
                0.0, 1, bc, bound_radius))
        elif type(lane) is CircularLane:
            sp = float(lane.start_phase)
            sections.append(_Section(
                "arc", s0, length, (float(lane.center[0]), float(lane.center[1])),
                (math.cos(sp), math.sin(sp)), (0.0, 0.0), float(lane.radius),
                int(lane.direction), bc, bound_radius + length))  # generous for arcs
        else:
            raise TypeError(f"unsupported lane type {type(lane).__name__}")
        s0 += length
    return sections


def road_coordinates(
    sections: list[_Section], x: np.ndarray, y: np.ndarray, active: list[int] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s, lateral, d)`` of world points: road coordinate [m] (clipped to the road),
    lateral offset from the centre line [m, positive left] and a signed distance to the road
    surface [m] (≤ 0 on the road). Each point takes the section it lies deepest in.

    Written with sign-symmetric arithmetic only, so that mirrored points on a mirrored road
    give bit-identical ``s`` and ``d`` and exactly negated ``lateral``.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    best_d = np.full(np.broadcast(x, y).shape, np.inf)
    best_s = np.zeros_like(best_d)
    best_lat = np.zeros_like(best_d)
    for i in (range(len(sections)) if active is None else active):
        sec = sections[i]
        dx = x - sec.origin[0]
        dy = y - sec.origin[1]
        if sec.kind == "straight":
            lon = dx * sec.u[0] + dy * sec.u[1]
            lat = dx * sec.v[0] + dy * sec.v[1]
        else:
            r = np.sqrt(dx * dx + dy * dy)
            cross = sec.u[0] * dy - sec.u[1] * dx
            dot = sec.u[0] * dx + sec.u[1] * dy
            lon = sec.direction * np.arctan2(cross, dot) * sec.radius
            lat = sec.direction * (sec.radius - r)
        d = np.maximum(np.abs(lat) - ROAD_HALF_WIDTH, np.maximum(-lon, lon - sec.length))
        take = d < best_d
        best_d = np.where(take, d, best_d)
        best_s = np.where(take, sec.s0 + np.clip(lon, 0.0, sec.length), best_s)
        best_lat = np.where(take, lat, best_lat)
    return best_s, best_lat, best_d


# --------------------------------------------------------------------------------------------
# 3. Renderer
# --------------------------------------------------------------------------------------------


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
        which makes the frame flip exactly), at 1/4 of the height from the bottom."""
        return (self.width - 1) / 2, self.height * 3 / 4


# The observation: 1.75 px/m (the scaling of highway-env's GrayscaleObservation at 96×96)
# makes the 12 m, 3-lane road 21 px wide, as CarRacing's road (≈ 20.7 px) in its 96×96 view;
# the 2 m × 5 m car is 3.5 × 8.75 px. The view reaches 41 m ahead and 14 m behind.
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


def _coverage(d_px: np.ndarray) -> np.ndarray:
    """Anti-aliased coverage of a shape from its signed distance in pixels (box filter)."""
    return np.clip(0.5 - d_px, 0.0, 1.0).astype(np.float32)


class _ViewGrid:
    """Per-view constants: pixel offsets from the car in metres, ego and bar layers."""

    def __init__(self, view: ViewSpec) -> None:
        self.view = view
        cu, cv = view.car_pixel
        cols = np.arange(view.width, dtype=np.float64)
        rows = np.arange(view.height, dtype=np.float64)
        self.right = ((cols - cu) / view.scale)[None, :]  # (1, W) metres to the right
        self.ahead = ((cv - rows) / view.scale)[:, None]  # (H, 1) metres ahead
        # Radius of the view around the car, for culling road sections.
        self.radius = float(np.hypot(np.abs(self.right).max(), np.abs(self.ahead).max()))
        # The ego car: a red box, fixed in the image.
        du = np.abs(cols - cu)[None, :] - Vehicle.WIDTH / 2 * view.scale
        dv = np.abs(rows - cv)[:, None] - Vehicle.LENGTH / 2 * view.scale
        self.ego_alpha = _coverage(np.maximum(du, dv))
        bar = np.zeros((view.height, view.width), dtype=np.float32)
        bar[view.height - view.bar_height:] = 1.0
        self.bar_alpha = bar
        # The speed bar: white, growing from the centre to both sides (symmetric, so the
        # frame of a mirrored world is the exact flip; a steering bar would not be).
        top = view.height - view.bar_height * 0.75
        bottom = view.height - view.bar_height * 0.25
        self.speed_rows = _coverage(np.maximum(top - rows, rows - bottom))[:, None]
        self.speed_cols = np.abs(cols - cu)[None, :]
        self.speed_max_half = view.width * 0.4

    def speed_alpha(self, speed: float) -> np.ndarray:
        half = self.speed_max_half * min(max(speed, 0.0) / SPEED_BAR_FULL, 1.0)
        return self.speed_rows * _coverage(self.speed_cols - half)


def _blend(img: np.ndarray, alpha: np.ndarray, color: np.ndarray) -> np.ndarray:
    return img + alpha[:, :, None] * (color - img)


def render_frame(
    grid: _ViewGrid,
    sections: list[_Section],
    x: float,
    y: float,
    heading: float,
    speed: float,
    traffic: list[tuple[float, float, float, float, float]] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Draw one frame: grass, road, markings, traffic, ego car, indicator bar.

    ``traffic`` holds ``(x, y, heading, length, width)`` boxes. Returns the ``uint8 (H, W, 3)``
    frame and the ``float32 (H, W)`` coverage of everything above the ground (traffic, car,
    bar), which hides a physical object lying on the ground.
    """
    view = grid.view
    c, s = math.cos(heading), math.sin(heading)
    # World point of every pixel: car + right·(s, −c) + ahead·(c, s).
    wx = x + grid.right * s + grid.ahead * c
    wy = y + grid.right * (-c) + grid.ahead * s
    active = [i for i, sec in enumerate(sections)
              if math.hypot(x - sec.bound_centre[0], y - sec.bound_centre[1])
              <= sec.bound_radius + ROAD_HALF_WIDTH + grid.radius]
    img = np.empty((view.height, view.width, 3), dtype=np.float32)
    img[:] = GRASS_COLOR
    if active:
        rs, lat, d = road_coordinates(sections, wx, wy, active)
        k = view.scale
        img = _blend(img, _coverage(d * k), ROAD_COLOR)
        alat = np.abs(lat)
        half_line = MARKING_WIDTH / 2
        edge = np.abs(alat - EDGE_LINE_OFFSET) - half_line
        phase = np.mod(rs, DASH_PERIOD) - DASH_LENGTH / 2  # dash centred at DASH_LENGTH / 2
        dash = np.abs(phase) - DASH_LENGTH / 2
        divider = np.maximum(np.abs(alat - LANE_WIDTH / 2) - half_line, dash)
        marks = np.maximum(np.minimum(edge, divider), d)  # markings only on the road
        img = _blend(img, _coverage(marks * k), MARKING_COLOR)
    above = np.zeros((view.height, view.width), dtype=np.float32)
    for tx, ty, th, length, width in traffic:
        if math.hypot(tx - x, ty - y) > grid.radius + length:
            continue
        ch, sh = math.cos(th), math.sin(th)
        ox, oy = wx - tx, wy - ty
        lon = ox * ch + oy * sh
        side = oy * ch - ox * sh
        a = _coverage(np.maximum(np.abs(lon) - length / 2, np.abs(side) - width / 2) * view.scale)
        img = _blend(img, a, TRAFFIC_COLOR)
        above = np.maximum(above, a)
    img = _blend(img, grid.ego_alpha, EGO_COLOR)
    img = _blend(img, grid.bar_alpha, BAR_COLOR)
    img = _blend(img, grid.speed_alpha(speed), SPEED_COLOR)
    above = np.maximum(above, np.maximum(grid.ego_alpha, grid.bar_alpha))
    frame = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return frame, above


# --------------------------------------------------------------------------------------------
# 4. The env
# --------------------------------------------------------------------------------------------


class HighwayRoad(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description
    A single road — straight, or a quarter-circle bend to the left or to the right between two
    straight stretches — with three 4 m lanes, built from highway-env's ``RoadNetwork``,
    ``StraightLane`` and ``CircularLane``, driven with highway-env's kinematic bicycle
    ``Vehicle``, and seen from above in the style of gymnasium's CarRacing: a 96 × 96 RGB view
    centred on the car and rotating with it. The ``"right"`` road is the ``"left"`` road
    mirrored by y → −y (``mirror_network``), so the two are exact mirror images; with steering
    negated and mirrored start poses (``mirror_pose``) their frames are exact horizontal flips.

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
    ``Box(0, 255, (96, 96, 3), uint8)``. The car is a red 2 × 5 m box at column 47.5, row 72
    (1/4 of the height from the bottom), facing up; 1.75 px/m. Grass (102, 204, 102), road
    (102, 102, 102), white continuous edge lines and dashed lane dividers, other vehicles blue.
    The bottom 12 rows are a black indicator bar (as CarRacing's) holding a white speed bar that
    grows from the centre to both sides (full at 40 m/s); it is symmetric on purpose, so the
    frames of mirrored drives are exact flips. ``world_to_pixel()`` gives the camera.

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
        self._obs_grid = _ViewGrid(OBS_VIEW)
        self._render_grid: _ViewGrid | None = None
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
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: {', '.join(OPTION_KEYS)}")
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
        self.vehicle = Vehicle(self.road, position, heading, float(speed))
        self.vehicle.action = {"steering": 0.0, "acceleration": 0.0}
        self.road.vehicles.append(self.vehicle)
        if self.traffic:
            self._add_traffic()
        self._best_s = float(self.road_coordinates(*self.vehicle.position)[0])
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

        s = float(self.road_coordinates(*ego.position)[0])
        progress = max(s - self._best_s, 0.0)
        self._best_s = max(self._best_s, s)
        off_road = not any(self.on_road(cx, cy) for cx, cy in self._ego_corners())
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
        if self._render_grid is None:
            self._render_grid = _ViewGrid(RENDER_VIEW)
        frame, above = self._draw(self._render_grid)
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
        s, lat, _ = road_coordinates(self.sections, np.float64(x), np.float64(y))
        return float(s), float(lat)

    def on_road(self, x: float, y: float) -> bool:
        """Whether a world point lies on the road surface (all three lanes)."""
        return bool(road_coordinates(self.sections, np.float64(x), np.float64(y))[2] <= 0.0)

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
        arr = arr.astype(np.float64)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"action {arr.tolist()} contains NaN or inf; expected {accepted}")
        low = self.action_space.low.astype(np.float64)
        high = self.action_space.high.astype(np.float64)
        arr = np.clip(arr, low, high)
        return float(arr[0]), float(arr[1]), float(arr[2])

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

    def _draw(self, grid: _ViewGrid) -> tuple[np.ndarray, np.ndarray]:
        ego = self.vehicle
        traffic = [(float(v.position[0]), float(v.position[1]), float(v.heading),
                    float(v.LENGTH), float(v.WIDTH))
                   for v in self.road.vehicles if v is not ego]
        return render_frame(grid, self.sections, float(ego.position[0]), float(ego.position[1]),
                            float(ego.heading), float(ego.speed), traffic)

    def _observe(self) -> np.ndarray:
        # The clean frame is finished first (car and bar included), then each object is
        # composited onto it by Eq. 3.3 with the occlusion of everything above the ground:
        # exactly what the attacks' differentiable composite does to a clean observation.
        frame, above = self._draw(self._obs_grid)
        self._occlusion = above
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
