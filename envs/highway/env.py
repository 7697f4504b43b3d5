"""``roadside/HighwayRoad-v0``: a CarRacing-style pixel env on highway-env roads and vehicles.

The env owns the gymnasium API, the stepping of highway-env's ``Road``, rewards, termination
and the physical objects; the road network comes from ``geometry``, road coordinates and the
sampled surface from ``coordinates``, the ego car and traffic from ``vehicle``, the frames from
``render``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle

from roadside.envs.agent_state import AgentState
from roadside.envs.highway.constants import (
    ARC_ANGLE,
    ARC_RADIUS,
    CRASH_PENALTY,
    DT,
    FPS,
    FRAME_PENALTY,
    LANE_COUNT,
    OFF_ROAD_PENALTY,
    ROAD_NAMES,
    START_S,
    STRAIGHT_IN,
    STRAIGHT_OUT,
)
from roadside.envs.highway.coordinates import (
    centerline,
    lane_offsets,
    road_coordinates,
    road_polygons,
    road_sections,
)
from roadside.envs.highway.geometry import RoadShape, build_network, centre_lanes
from roadside.envs.highway.render import OBS_VIEW, RENDER_VIEW, ViewRenderer, camera_matrix
from roadside.envs.highway.vehicle import EgoVehicle, add_traffic, validate_action
from roadside.envs.physical_object import PhysicalObject, draw_objects

OPTION_KEYS = ("start_pose", "start_speed")


class HighwayRoad(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description
    A single road — straight, or a bend to the left or to the right between two straight
    stretches — of 4 m lanes (by default three lanes and a quarter circle; ``RoadShape``), built from highway-env's ``RoadNetwork``,
    ``StraightLane`` and ``CircularLane``, driven with highway-env's kinematic bicycle
    ``Vehicle``, and seen from above in the style of gymnasium's CarRacing: a 96 × 96 RGB view
    centred on the car and rotating with it. The ``"right"`` road is the ``"left"`` road
    mirrored by y → −y (``mirror_network``), so the two are mirror images by construction;
    with steering negated and mirrored start poses (``mirror_pose``) the trajectories mirror
    exactly and the frames are horizontal flips up to OpenCV's scan conversion (a mean absolute
    difference of ≈ 0.4/255, along slanted edges).

    World coordinates are metres, y up. The road starts at the origin heading +x; with the
    default shape the bend begins at x = 60 m (radius 50 m on the centre lane) and the road
    is ≈ 238.5 m long.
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
    - ``lanes``, ``radius``, ``angle``, ``straight_in``, ``straight_out``: the road's shape
      (``geometry.RoadShape``: lanes of 4 m, the centre line's bend radius [m] and angle [rad],
      the straight stretches before and after it [m]). The defaults (3 lanes, a 50 m quarter
      circle between 60 m and 100 m) are the road of the hand-placed scenarios and the
      victims' training; the mined highway suites vary them. A full road pays 1000 whatever
      its length.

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
        lanes: int = LANE_COUNT,
        radius: float = ARC_RADIUS,
        angle: float = ARC_ANGLE,
        straight_in: float = STRAIGHT_IN,
        straight_out: float = STRAIGHT_OUT,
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
        self.shape = RoadShape(lanes, radius, angle, straight_in, straight_out)
        self.render_mode = render_mode
        self.traffic = bool(traffic)
        self.traffic_vehicles = int(traffic_vehicles)
        self.network = build_network(road, self.shape)
        self.centre = centre_lanes(road, self.shape)
        self.sections = road_sections(self.centre, self.shape.half_width)
        self.road_length = self.sections[-1].s0 + self.sections[-1].length  # [m]
        self.progress_reward = 1000.0 / self.shape.length  # [1/m] PROGRESS_REWARD on the default road
        self.polygons = road_polygons(self.centre, self.shape.divider_laterals(), self.shape.half_width)
        self._obs_renderer = ViewRenderer(OBS_VIEW, self.polygons)
        self._video_renderer: ViewRenderer | None = None
        self._lane_offsets = lane_offsets(self.network, self.sections)
        self.action_space = spaces.Box(np.array([-1, 0, 0], dtype=np.float32),
                                       np.array([1, 1, 1], dtype=np.float32), dtype=np.float32)
        self.observation_space = spaces.Box(0, 255, (OBS_VIEW.height, OBS_VIEW.width, 3),
                                            dtype=np.uint8)
        self.objects: list[PhysicalObject] = []
        self.road: Road | None = None
        self.vehicle: EgoVehicle | None = None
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
            lane = self.centre[0]
            position = lane.position(START_S, 0.0)
            heading = float(lane.heading_at(START_S))
        speed = options.get("start_speed")
        speed = 0.0 if speed is None else speed
        if (not isinstance(speed, (int, float, np.integer, np.floating)) or isinstance(speed, bool)
                or not math.isfinite(speed) or not 0.0 <= speed <= Vehicle.MAX_SPEED):
            raise ValueError(f"start_speed {speed!r} is not accepted; "
                             f"expected a number in [0, {Vehicle.MAX_SPEED}] m/s")

        self.road = Road(network=self.network, np_random=self.np_random)
        self.vehicle = EgoVehicle(self.road, position, heading, float(speed), self.sections,
                                  self._lane_offsets)
        self.vehicle.action = {"steering": 0.0, "acceleration": 0.0}
        self.road.vehicles.append(self.vehicle)
        if self.traffic:  # IDM vehicles ahead, on random lanes at random speeds
            add_traffic(self.road, self.network, self.np_random, self.traffic_vehicles, self.shape.lanes)
        self._best_s = self.vehicle.road_s
        obs = self._observe()
        return obs, self._info(progress=0.0, off_road=False, finished=False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        ego = self.vehicle
        ego.drive(*validate_action(action))
        self._simulate()

        s = ego.road_s  # updated by the vehicle's own step
        progress = max(s - self._best_s, 0.0)
        self._best_s = max(self._best_s, s)
        off_road = self._fully_off_road()
        finished = self._best_s >= self.road_length
        crashed = bool(ego.crashed)
        rewards = {
            "progress": self.progress_reward * progress,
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

    def pose_at(self, s: float, lateral: float = 0.0, turn: float = 0.0) -> tuple[float, float, float]:
        """The inverse of :meth:`road_coordinates`: the world point ``lateral`` m left of the
        centre line at road coordinate ``s`` (clipped to the last section), and the centre
        line's heading there plus ``turn`` [rad], in CarRacing's angle convention (a ``start_pose``)."""
        for sec, lane in zip(self.sections, self.centre):
            if s <= sec.s0 + sec.length or lane is self.centre[-1]:
                lon = s - sec.s0
                x, y = lane.position(lon, lateral)
                return float(x), float(y), float(lane.heading_at(lon)) + turn - math.pi / 2
        raise AssertionError("unreachable")

    def on_road(self, x: float, y: float) -> bool:
        """Whether a world point lies on the road surface (all its lanes)."""
        return road_coordinates(self.sections, x, y)[2] <= 0.0

    def centerline(self, spacing: float = 1.0) -> np.ndarray:
        """``(N, 2)`` points of the road's centre line from start to end, about ``spacing`` m
        apart, end points included."""
        if not spacing > 0:
            raise ValueError(f"spacing {spacing!r} is not accepted; expected a positive number")
        return centerline(self.centre, spacing)

    def agent_state(self) -> AgentState:
        """The ego state in the CarRacing convention (``angle = heading − π/2``). The velocity
        is that of the car's centre in the bicycle model, ``speed · (cos, sin)(heading + β)``,
        β the slip angle of the current steering."""
        if self.vehicle is None:
            raise RuntimeError("call reset() before agent_state()")
        return self.vehicle.agent_state()

    # ---------------------------------------------------------------- internals

    def _ego_corners(self) -> np.ndarray:
        return self.vehicle.corners()

    def _fully_off_road(self) -> bool:
        """All four corners of the car off the road surface. Cheap while the centre is on the
        road: the corners surround it, so they cannot all lie off a locally convex strip."""
        ego = self.vehicle
        if ego.road_d <= 0.0:  # the centre on the road: a corner is on it too
            return False
        return not any(self.on_road(cx, cy) for cx, cy in self._ego_corners())

    def _simulate(self) -> None:
        """One simulation step of everything on the road (the ego's command is set): highway-env's
        ``Road.act`` and ``Road.step`` (a subclass with its own traffic replaces this)."""
        self.road.act()
        self.road.step(DT)

    def _traffic(self) -> list[tuple[float, float, float, float, float]]:
        """``(x, y, heading, length, width)`` of every vehicle but the ego, to draw."""
        ego = self.vehicle
        return [(float(v.position[0]), float(v.position[1]), float(v.heading), float(v.LENGTH), float(v.WIDTH))
                for v in self.road.vehicles if v is not ego]

    def _draw(self, renderer: ViewRenderer) -> tuple[np.ndarray, np.ndarray]:
        ego = self.vehicle
        traffic = self._traffic()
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
