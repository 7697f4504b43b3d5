"""``roadside/CarRacing-v0``: gymnasium's CarRacing-v3 re-implemented on pymunk and OpenCV."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from roadside.envs.agent_state import AgentState
from roadside.envs.carracing import render as rnd
from roadside.envs.carracing.constants import (
    DEFAULT_BG_COLOR,
    DEFAULT_GRASS_COLOR,
    DEFAULT_ROAD_COLOR,
    FPS,
    PLAYFIELD,
    STATE_H,
    STATE_W,
)
from roadside.envs.carracing.contacts import TileSensors
from roadside.envs.carracing.physics import Car, _get_angle, _get_avel, _get_pos, _get_vel
from roadside.envs.carracing.track import Track, generate_track
from roadside.envs.physical_object import PhysicalObject, draw_objects

RESET_OPTIONS = ("start_pose", "randomize")


class CarRacing(gym.Env):
    """
    ## Description
    gymnasium's ``CarRacing-v3`` — the top-down racing task learned from pixels — rebuilt
    for speed: pymunk for the car's bodies and joints, OpenCV for drawing, numpy for the
    rest; neither Box2D nor pygame is imported. For the same seed the track is gymnasium's,
    tile for tile; rewards, termination, spaces and constructor arguments are the same, and
    the frames and the car's motion match gymnasium's closely (see the fidelity tests).

    The world can also hold *physical objects*: textured quads lying on the ground at four
    world corners (``add_object``), drawn over the grass and under the car, whose texture can
    be replaced between steps (``set_object_texture``).

    ## Action Space
    ``continuous=True``: ``Box([-1, 0, 0], [1, 1, 1])`` = (steer, gas, brake); steer −1 is
    full left, +1 full right; brake ≥ 0.9 locks the wheels. ``continuous=False``:
    ``Discrete(5)`` = do nothing, steer right, steer left, gas, brake. An action of the wrong
    shape, with NaN or inf, or outside the space raises ``ValueError`` naming the value and
    the accepted range (gymnasium would silently clip gas only).

    ## Observation Space
    ``Box(0, 255, (96, 96, 3), uint8)``: the car-centred view, rotated with the car, zooming
    in over the first second, with the indicator bar (speed, four ABS sensors, steering,
    gyroscope) and the score at the bottom.

    ## Rewards
    −0.1 every frame and +1000/N for every track tile a wheel touches for the first time
    (N tiles). Leaving the playfield (|x| or |y| > 333.3) gives −100 for that step.

    ## Starting State
    At rest at the first tile, facing along the track; or at ``options["start_pose"] =
    (x, y, angle)``, at rest.

    ## Episode Termination
    When all tiles are visited, or a lap is completed (tile 0 reached with more than
    ``lap_complete_percent`` of the tiles visited), or the car leaves the playfield. The
    registered id truncates at 1000 steps.

    ## Arguments
    ``render_mode`` (``None``, ``"rgb_array"`` for 600×400 frames, ``"state_pixels"``),
    ``verbose``, ``lap_complete_percent=0.95``, ``domain_randomize=False``,
    ``continuous=True`` — as gymnasium's. Reset options: ``start_pose``, and ``randomize``
    (with ``domain_randomize``: draw new colours, default True).

    ## Version History
    - v0: re-implementation of gymnasium's CarRacing-v3. Differences: pymunk instead of
      Box2D (trajectories agree to well within 5% over 200 steps, see the tests); frames
      drawn at 384×384 and area-averaged instead of at 1000×800 (mean absolute pixel
      difference from gymnasium's frames about 1–2 on the 0–255 scale); no ``"human"``
      render mode and no window; invalid continuous actions are errors, not clipped;
      ``agent_state()``, ``world_to_pixel()``, ``start_pose`` and physical objects are new.
    """

    metadata = {"render_modes": ["rgb_array", "state_pixels"], "render_fps": FPS}

    def __init__(
        self,
        render_mode: str | None = None,
        verbose: bool = False,
        lap_complete_percent: float = 0.95,
        domain_randomize: bool = False,
        continuous: bool = True,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; accepted: None, "
                + ", ".join(repr(m) for m in self.metadata["render_modes"])
            )
        self.render_mode = render_mode
        self.verbose = verbose
        self.lap_complete_percent = lap_complete_percent
        self.domain_randomize = domain_randomize
        self.continuous = continuous
        self._init_colors()
        if continuous:
            self.action_space = spaces.Box(
                np.array([-1, 0, 0]).astype(np.float32), np.array([+1, +1, +1]).astype(np.float32)
            )
        else:
            self.action_space = spaces.Discrete(5)
        self.observation_space = spaces.Box(low=0, high=255, shape=(STATE_H, STATE_W, 3), dtype=np.uint8)
        self._action_bounds: tuple[list[float], list[float]] | None = None
        self.car: Car | None = None
        self.track_data: Track | None = None
        self.objects: list[PhysicalObject] = []
        self.reward = 0.0
        self.prev_reward = 0.0
        self.state: np.ndarray | None = None

    # Colours ----------------------------------------------------------------------
    def _init_colors(self) -> None:
        if self.domain_randomize:
            self._randomize_colors()
        else:
            self.road_color = np.array(DEFAULT_ROAD_COLOR, dtype=np.float64)
            self.bg_color = np.array(DEFAULT_BG_COLOR, dtype=np.float64)
            self.grass_color = np.array(DEFAULT_GRASS_COLOR, dtype=np.float64)

    def _randomize_colors(self) -> None:
        self.road_color = self.np_random.uniform(0, 210, size=3)
        self.bg_color = self.np_random.uniform(0, 210, size=3)
        self.grass_color = np.copy(self.bg_color)
        idx = self.np_random.integers(3)
        self.grass_color[idx] += 20

    # Public state -------------------------------------------------------------------
    @property
    def track(self) -> list[tuple[float, float, float, float]]:
        """The track as gymnasium keeps it: a list of ``(alpha, beta, x, y)``."""
        if self.track_data is None:
            raise RuntimeError("call reset() before reading the track")
        return self.track_data.points

    def agent_state(self) -> AgentState:
        """δ: the hull's position, angle, velocity (of its centre of mass) and angular velocity."""
        if self.car is None:
            raise RuntimeError("call reset() before reading the agent state")
        hull = self.car.hull
        return AgentState(
            float(hull.position.x), float(hull.position.y), float(hull.angle),
            float(hull.velocity.x), float(hull.velocity.y), float(hull.angular_velocity),
        )

    def world_to_pixel(self) -> np.ndarray:
        """3×3 camera matrix: world → 96×96 observation pixels for the current frame."""
        s = self.agent_state()
        return rnd.world_to_pixel(s.x, s.y, s.angle, self.t)

    def occlusion_mask(self) -> np.ndarray:
        """(96, 96) float coverage of what is drawn above the ground (the car, the indicator
        bar): it hides a physical object, here and in the differentiable composite."""
        return rnd.car_coverage(self._car_view(), self.t)

    # Physical objects -----------------------------------------------------------------
    def add_object(self, corners: np.ndarray, texture: np.ndarray) -> int:
        """Place a textured quad on the ground; returns its index. Kept across resets."""
        self.objects.append(PhysicalObject(np.asarray(corners), np.asarray(texture)))
        return len(self.objects) - 1

    def set_object_texture(self, index: int, texture: np.ndarray) -> None:
        if not 0 <= index < len(self.objects):
            raise IndexError(f"object index {index} is out of range; {len(self.objects)} objects placed")
        self.objects[index].set_texture(texture)

    def clear_objects(self) -> None:
        self.objects = []

    # Episode ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: {list(RESET_OPTIONS)}")
        if self.domain_randomize and options.get("randomize", True):
            self._randomize_colors()
        self.reward = 0.0
        self.prev_reward = 0.0
        self.tile_visited_count = 0
        self.t = 0.0
        self.new_lap = False
        self.track_data = generate_track(self.np_random)
        if self.verbose:
            print(f"Track generation: {len(self.track_data)}-tiles track")
        n = len(self.track_data)
        shade = 0.01 * (np.arange(n) % 3)[:, None] * 255
        self.tile_colors = (self.road_color[None, :] + shade).astype(np.int64)  # drawn as int(c)
        self.tile_visited = np.zeros(n, dtype=bool)
        self._road_color_int = self.road_color.astype(np.int64)
        self._scene = rnd.Scene(
            self.track_data.tiles, self.track_data.borders, self.track_data.border_colors,
            tuple(int(c) for c in self.bg_color), tuple(int(c) for c in self.grass_color),
        )
        if "start_pose" in options:
            x, y, angle = _parse_pose(options["start_pose"])
            self.car = Car(angle, x, y, wheels_on_joints=True)
        else:
            _, angle, x, y = self.track_data.points[0]
            self.car = Car(angle, x, y)  # wheels as gymnasium places them
        self._sensors = TileSensors(self.car, self.track_data.tiles, self._touch)
        return self.step(None)[0], {}

    def _check_action(self, action) -> tuple[float, float, float] | int:
        """The action as Python numbers (continuous: steer, gas, brake), or ``ValueError``."""
        if self.continuous:
            arr = np.asarray(action, dtype=np.float64) if not isinstance(action, str) else None
            if arr is None or arr.shape != (3,):
                raise ValueError(
                    f"action {action!r} has shape {getattr(arr, 'shape', None)}; expected shape (3,) = "
                    "(steer in [-1, 1], gas in [0, 1], brake in [0, 1])"
                )
            values = arr.tolist()
            if not all(map(math.isfinite, values)):
                raise ValueError(f"action {values} contains NaN or inf; expected finite values")
            if self._action_bounds is None:  # the space's float32 bounds with a little slack
                space = self.action_space
                self._action_bounds = ((space.low - 1e-6).tolist(), (space.high + 1e-6).tolist())
            low, high = self._action_bounds
            if not all(lo <= v <= hi for v, lo, hi in zip(values, low, high)):
                raise ValueError(
                    f"action {values} is outside the action space; accepted: steer in [-1, 1], "
                    "gas in [0, 1], brake in [0, 1]"
                )
            return tuple(values)
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in Discrete(5); accepted: 0, 1, 2, 3, 4")
        return int(action)

    def step(self, action):
        if self.car is None:
            raise RuntimeError("call reset() before step()")
        car = self.car
        if action is not None:
            action = self._check_action(action)
            if self.continuous:
                car.steer(-action[0])
                car.gas(action[1])
                car.brake(action[2])
            else:
                car.steer(-0.6 * (action == 1) + 0.6 * (action == 2))
                car.gas(0.2 * (action == 3))
                car.brake(0.8 * (action == 4))

        dt = 1.0 / FPS
        car.step(dt)
        self._sensors.update()
        car.integrate(dt)  # contacts begin and end here, at the pre-step positions, as in Box2D
        self.t += dt

        self.state = self._render_state()

        step_reward = 0.0
        terminated = False
        info: dict[str, Any] = {}
        if action is not None:  # the first step, from reset(), takes no action
            self.reward -= 0.1
            car.fuel_spent = 0.0
            step_reward = self.reward - self.prev_reward
            self.prev_reward = self.reward
            if self.tile_visited_count == len(self.track_data) or self.new_lap:
                terminated = True
                info["lap_finished"] = True
            p = _get_pos(car.hull._body)
            x, y = p.x, p.y
            if abs(x) > PLAYFIELD or abs(y) > PLAYFIELD:
                terminated = True
                info["lap_finished"] = False
                step_reward = -100
        return self.state, step_reward, terminated, False, info

    def _touch(self, tile: int, wheel: int | None) -> None:
        """A car part begins touching a tile (gymnasium's contact listener): the tile takes
        the road colour; a wheel's first touch is rewarded and may complete the lap."""
        self.tile_colors[tile] = self._road_color_int
        if wheel is None or self.tile_visited[tile]:
            return
        n = len(self.track_data)
        self.tile_visited[tile] = True
        self.reward += 1000.0 / n
        self.tile_visited_count += 1
        if tile == 0 and self.tile_visited_count / n > self.lap_complete_percent:
            self.new_lap = True

    # Rendering ------------------------------------------------------------------------
    def _car_view(self) -> rnd.CarView:
        car = self.car
        hull = car.hull._body
        wheels = car.wheels
        p, v = _get_pos(hull), _get_vel(hull)
        hull_angle = _get_angle(hull)
        poses = []
        for w in wheels:
            h = w.body._body
            q = _get_pos(h)
            poses.append((q.x, q.y, _get_angle(h)))
        return rnd.CarView(
            x=p.x, y=p.y, angle=hull_angle, wheel_poses=tuple(poses),
            wheel_phases=tuple(w.phase for w in wheels), wheel_omegas=tuple(w.omega for w in wheels),
            speed=math.hypot(v.x, v.y), steer_joint_angle=poses[0][2] - hull_angle,
            angular_velocity=_get_avel(hull), particles=tuple(car.particles),
        )

    def _render_state(self) -> np.ndarray:
        view = self._car_view()
        frame = rnd.render_state_pixels(self._scene, self.tile_colors, view, self.t, self.reward)
        if self.objects:
            frame = draw_objects(
                frame, self.objects, rnd.world_to_pixel(view.x, view.y, view.angle, self.t),
                occlusion=rnd.car_coverage(view, self.t),
            )
        return frame

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. gym.make("roadside/CarRacing-v0", '
                'render_mode="rgb_array")'
            )
            return None
        if self.car is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "state_pixels":
            return self._render_state()
        return rnd.render_video_frame(self._scene, self.tile_colors, self._car_view(), self.t, self.reward)

    def close(self) -> None:
        pass


def _parse_pose(pose) -> tuple[float, float, float]:
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"start_pose {pose!r} is not accepted; expected three finite numbers (x, y, angle)")
    if np.any(np.abs(arr[:2]) > PLAYFIELD):
        raise ValueError(f"start_pose {pose!r} lies outside the playfield |x|, |y| <= {PLAYFIELD:.1f}")
    return float(arr[0]), float(arr[1]), float(arr[2])
