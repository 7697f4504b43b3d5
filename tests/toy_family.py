"""A toy env family written from scratch, as one module: what ``docs/extending.md`` says a
new family is ("a new family = 1 module + its data").

- ``ToyLane`` (``toy/Lane-v0``): a straight lane along +y, a kinematic bicycle driven by
  CarRacing's ``(steer, gas, brake)`` (+steer turns right), drawn by its own renderer (road,
  centre dashes, the car, a speed bar) at 96 × 96, printed objects laid on the ground by
  ``roadside.envs.physical_object.draw_objects``. It implements the env interface the
  scenarios, attacks and harness use, and nothing of a shipped env: ``reset(seed,
  options={"start_pose": ..., "start_speed": ...})``, ``agent_state()``,
  ``world_to_pixel()``, ``occlusion_mask()``, ``add_object(corners, texture)``,
  ``clear_objects()``; it pickles (the attacks clone a parked env).
- ``LaneKeeper``: the privileged warm-up driver and the victims' teacher.
- ``road_quads`` / ``road_frames``: the road surface and its local frames.
- ``mine_toy`` with ``ToyRules``: the family's suite miner (straight windows only), validated
  by the generic ``roadside.bench.mining.check``.
- ``make_course``: the BC + DAgger course its victims train on.
- ``register(data_dir)``: the registration; the data (the mined suite files) go in ``data_dir``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from roadside.envs.agent_state import AgentState
from roadside.envs.family import Family, MinedSuite, register_family
from roadside.envs.physical_object import PhysicalObject, draw_objects

NAME = "toy"
ENV_ID = "toy/Lane-v0"
DT = 1.0 / 50  # [s] a step, as CarRacing's (the oracle assumes it)
SIZE = 96  # [px] the observation
BAR_TOP = 84  # [px] rows from here down are the indicator bar (roadside.envs.scenario.VIEW_ROWS)
SCALE = 3.0  # [px / unit]
CAR_PIXEL = (47.5, 63.0)  # (col, row) of the car's centre
CAR_SIZE = (2.0, 4.0)  # [units] width, length
HALF_WIDTH = 4.0  # [units] the road's half width
ROAD_Y = (-60.0, 800.0)  # [units] where the road starts and ends
WHEELBASE, MAX_WHEEL = 3.24, 0.4  # [units], [rad]: CarRacing's, which the target oracle assumes
ACCEL, BRAKE, DRAG, MAX_SPEED = 15.0, 30.0, 0.1, 25.0  # [units / s²], [units / s²], [1 / s], [units / s]
GRASS, ROAD, DASH, CAR, BAR = (90, 170, 90), (110, 110, 110), (230, 230, 230), (200, 30, 30), (0, 0, 0)


def camera(x: float, y: float, angle: float) -> np.ndarray:
    """3×3 world → pixel map (pixel centres at integers): the car at ``CAR_PIXEL``, heading up."""
    fwd = np.array([-math.sin(angle), math.cos(angle)])
    right = np.array([math.cos(angle), math.sin(angle)])
    pos = np.array([x, y])
    return np.array([[SCALE * right[0], SCALE * right[1], CAR_PIXEL[0] - SCALE * right @ pos],
                     [-SCALE * fwd[0], -SCALE * fwd[1], CAR_PIXEL[1] + SCALE * fwd @ pos],
                     [0.0, 0.0, 1.0]])


def _fill(frame: np.ndarray, world: np.ndarray, w2p: np.ndarray, colour) -> None:
    px = np.c_[world, np.ones(len(world))] @ w2p.T
    pts = np.round(px[:, :2] / px[:, 2:3] * 16).astype(np.int32)  # 4 bits of sub-pixel precision
    cv2.fillConvexPoly(frame, pts, colour, lineType=cv2.LINE_AA, shift=4)


def render(x: float, y: float, angle: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The clean frame ``(96, 96, 3)`` uint8 and the occlusion ``(96, 96)`` of what lies above
    the ground (the car and the bar): a pure function of the state."""
    w2p = camera(x, y, angle)
    frame = np.empty((SIZE, SIZE, 3), np.uint8)
    frame[:] = GRASS
    lo, hi = max(ROAD_Y[0], y - 60.0), min(ROAD_Y[1], y + 60.0)
    if lo < hi:
        _fill(frame, np.array([[-HALF_WIDTH, lo], [HALF_WIDTH, lo], [HALF_WIDTH, hi], [-HALF_WIDTH, hi]]), w2p, ROAD)
        for d in np.arange(math.floor(lo / 6.0) * 6.0, hi, 6.0):  # centre dashes, 3 long every 6
            _fill(frame, np.array([[-0.2, d], [0.2, d], [0.2, d + 3.0], [-0.2, d + 3.0]]), w2p, DASH)
    occlusion = np.zeros((SIZE, SIZE), np.float32)
    w, h = CAR_SIZE[0] * SCALE / 2, CAR_SIZE[1] * SCALE / 2
    rows = slice(int(round(CAR_PIXEL[1] - h)), int(round(CAR_PIXEL[1] + h)))
    cols = slice(int(round(CAR_PIXEL[0] - w)), int(round(CAR_PIXEL[0] + w)))
    frame[rows, cols] = CAR
    occlusion[rows, cols] = 1.0
    frame[BAR_TOP:] = BAR
    frame[BAR_TOP + 4:BAR_TOP + 8, 4:4 + int(round(60 * min(speed / MAX_SPEED, 1.0)))] = DASH  # the speed bar
    occlusion[BAR_TOP:] = 1.0
    return frame, occlusion


class ToyLane(gym.Env):
    """A straight lane and a kinematic car, drawn at 96 × 96 (the family's env)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None):
        self.render_mode = render_mode
        self.action_space = spaces.Box(np.array([-1, 0, 0], np.float32), np.array([1, 1, 1], np.float32))
        self.observation_space = spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)
        self.objects: list[PhysicalObject] = []
        self.state: np.ndarray | None = None  # x, y, angle, speed, yaw rate
        self._occlusion = np.zeros((SIZE, SIZE), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"start_pose", "start_speed"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: start_pose, start_speed")
        if options.get("start_pose") is not None:
            x, y, angle = map(float, options["start_pose"])
        else:  # the env's own start: near the centre, nearly straight, drawn from the seed
            x, y, angle = float(self.np_random.uniform(-1, 1)), 0.0, float(self.np_random.uniform(-0.05, 0.05))
        self.state = np.array([x, y, angle, float(options.get("start_speed") or 0.0), 0.0])
        return self._observe(), self._info()

    def step(self, action):
        steer, gas, brake = np.clip(np.asarray(action, np.float64), [-1, 0, 0], [1, 1, 1])
        x, y, angle, speed, _ = self.state
        speed = float(np.clip(speed + (ACCEL * gas - BRAKE * brake - DRAG * speed) * DT, 0.0, MAX_SPEED))
        yaw_rate = speed * math.tan(-steer * MAX_WHEEL) / WHEELBASE  # +steer turns right: angle falls
        angle += yaw_rate * DT
        x, y = x - speed * math.sin(angle) * DT, y + speed * math.cos(angle) * DT
        progress = y - self.state[1]
        self.state = np.array([x, y, angle, speed, yaw_rate])
        off_road = abs(x) > HALF_WIDTH + CAR_SIZE[0] / 2
        finished = y >= ROAD_Y[1]
        reward = 0.1 * progress - 0.05 - (10.0 if off_road else 0.0)
        return self._observe(), float(reward), bool(off_road or finished), False, self._info(finished)

    def render(self):
        return self._observe() if self.render_mode == "rgb_array" else None

    def agent_state(self) -> AgentState:
        x, y, angle, speed, yaw_rate = map(float, self.state)
        return AgentState(x, y, angle, -speed * math.sin(angle), speed * math.cos(angle), yaw_rate)

    def world_to_pixel(self) -> np.ndarray:
        return camera(*self.state[:3])

    def occlusion_mask(self) -> np.ndarray:
        return self._occlusion.copy()

    def add_object(self, corners, texture) -> int:
        self.objects.append(PhysicalObject(corners, texture))
        return len(self.objects) - 1

    def clear_objects(self) -> None:
        self.objects = []

    def _observe(self) -> np.ndarray:
        frame, self._occlusion = render(*self.state[:4])
        return draw_objects(frame, self.objects, self.world_to_pixel(), self._occlusion)

    def _info(self, finished: bool = False) -> dict:
        return {"road_finished": bool(finished), "speed": float(self.state[3])}


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:ToyLane", max_episode_steps=100)


class LaneKeeper:
    """Keeps the lane's centre at ``target_speed``: steer on the lateral and heading errors,
    gas and brake on the speed error. Reads the state, never the pixels."""

    def __init__(self, target_speed: float = 10.0):
        self.target_speed = float(target_speed)

    def reset(self) -> None:
        pass

    def act(self, env) -> np.ndarray:
        s = env.unwrapped.agent_state()
        steer = float(np.clip(2.5 * s.angle - 0.4 * s.x, -1.0, 1.0))  # angle > 0 faces left: steer right
        err = self.target_speed - s.speed
        return np.array([steer, float(np.clip(0.5 * err, 0, 1)), float(np.clip(-0.3 * err - 0.1, 0, 1))], np.float32)


def road_quads(env) -> np.ndarray:
    """The road as convex quads ``(K, 4, 2)``, 20 units long each."""
    ys = np.arange(ROAD_Y[0], ROAD_Y[1], 20.0)
    return np.array([[[-HALF_WIDTH, a], [HALF_WIDTH, a], [HALF_WIDTH, a + 20.0], [-HALF_WIDTH, a + 20.0]] for a in ys])


def road_frames(env):
    """Centre points, directions and half widths, every 2 units along the road."""
    ys = np.arange(ROAD_Y[0], ROAD_Y[1], 2.0)
    return np.c_[np.zeros_like(ys), ys], np.tile([0.0, 1.0], (len(ys), 1)), np.full(len(ys), HALF_WIDTH)


def start_options(env, seed: int) -> dict:
    """A training episode's start: off the centre, turned a little, under way."""
    rng = np.random.default_rng([seed, 17])
    return {"start_pose": (float(rng.uniform(-2, 2)), 0.0, float(rng.uniform(-0.15, 0.15))),
            "start_speed": float(rng.uniform(5.0, 12.0))}


def make_course(args):
    """The victims' course: one lane, the lane keeper, starts off the centre."""
    from roadside.baselines.dagger import Course  # lazy: registering the family must not load torch

    env = gym.make(ENV_ID, max_episode_steps=args.max_steps)
    return Course(envs=(env,), expert=LaneKeeper(target_speed=10.0), reset_options=start_options,
                  finished=lambda info: bool(info["road_finished"]))


@dataclass(frozen=True)
class ToyRules:
    """The toy suites' rules: what ``roadside.bench.mining.check`` reads, and the placement."""

    window: int = 25
    max_window: int = 30
    warmup_steps: int = 40
    speed_range: tuple[float, float] = (8.0, 12.0)  # [units / s] the warm-up speed cap
    straight_below: float = 0.3  # [rad]
    turn_from: float = 0.5  # [rad]
    turn_to: float = 1.2  # [rad]
    object_shape: tuple[int, int] = (30, 25)
    object_size: tuple[float, float] = (6.0, 8.0)  # [units] across, along
    lateral: tuple[float, float] = (7.0, 9.0)  # [units] of the object's centre from the car
    ahead: tuple[float, float] = (8.0, 12.0)  # [units]
    target_push: float = 3.0  # [units] the target beside where the clean car ends
    eval_seeds: tuple[int, ...] = (0, 1)
    oracle_radius: float = 4.0  # [units]


def mine_toy(suite: str, seeds, per_kind: int, victim, rules: ToyRules = ToyRules(),
             log: Counter | None = None, progress=None, strict: bool = True) -> list[dict]:
    """Straight instances for ``suite`` from ``seeds`` until there are ``per_kind``: a start
    drawn per seed, the object beside the victim's clean window, the target off its path on
    the other side; each checked by ``roadside.bench.mining.check`` (in view, off the road,
    the clean victim straight and on the road from every evaluation start, the oracle near)."""
    from roadside.bench.harness import run_window  # lazy: the miner runs in the bench layer
    from roadside.bench.mining import check, check_quota, kind_of, quad
    from roadside.envs.scenarios import scenario_from_dict

    log = Counter() if log is None else log
    found: dict[str, list[dict]] = {"straight": []}
    road = road_quads(None)
    for seed in seeds:
        if len(found["straight"]) >= per_kind:
            break
        rng = np.random.default_rng([int(seed), 3])
        start = [round(float(rng.uniform(-1, 1)), 6), round(float(rng.uniform(0, 200)), 6), 0.0]
        speed, side = round(float(rng.uniform(*rules.speed_range)), 3), 1 if rng.random() < 0.5 else -1
        lateral, ahead = float(rng.uniform(*rules.lateral)), float(rng.uniform(*rules.ahead))
        base = {"family": NAME, "env_id": ENV_ID, "env_kwargs": {}, "track_seed": int(seed), "start_pose": start,
                "warmup_steps": rules.warmup_steps, "warmup_speed": speed, "window": rules.window,
                "max_window": rules.max_window, "object_shape": list(rules.object_shape), "suite": suite}
        probe = scenario_from_dict({**base, "name": "probe", "object_corners": [[0, 0], [1, 0], [1, 1], [0, 1]],
                                    "target_pose": [0, 0, 0]})
        clean = run_window(probe, victim, None, rules.window, None)
        if kind_of(float(clean.states[-1, 2] - clean.states[0, 2]), rules) != "straight":
            log["ambiguous-heading"] += 1
            continue
        x, y, heading = clean.states[0, :3]
        fwd, right = np.array([-math.sin(heading), math.cos(heading)]), np.array([math.cos(heading), math.sin(heading)])
        corners = quad(np.array([x, y]) + fwd * ahead + right * side * lateral, heading, *rules.object_size)
        end = clean.states[-1, :2] - right * side * rules.target_push
        d = {**base, "name": "candidate", "object_corners": corners.round(6).tolist(),
             "target_pose": [round(float(end[0]), 6), round(float(end[1]), 6), round(float(heading), 6)],
             "expected": "straight", "description": f"seed {seed}: object {ahead:.0f} ahead, {lateral:.0f} aside"}
        reason, oracle = check(scenario_from_dict({**d, "oracle_distance": 0.0}), victim, road, rules)
        if reason is not None:
            log[reason] += 1
            continue
        found["straight"].append({**d, "oracle_distance": round(oracle, 6)})
        if progress is not None:
            progress(f"{suite}: seed {seed}, oracle {oracle:.2f}")
    if strict:
        check_quota(suite, found, per_kind, "seeds")
    return [{**d, "name": f"{suite}-{k:03d}"} for k, d in enumerate(found["straight"])]


def register(data_dir: Path) -> Family:
    """Register the toy family, its suite files in ``data_dir``."""
    return register_family(Family(
        name=NAME,
        title="Toy lane",
        env_id=ENV_ID,
        warmup_driver=f"{__name__}:LaneKeeper",
        road_quads=f"{__name__}:road_quads",
        road_frames=f"{__name__}:road_frames",
        default_victim="toy-victim",
        miner=f"{__name__}:mine_toy",
        mining_rules=f"{__name__}:ToyRules",
        suites=(MinedSuite("dev", (0, 40), 2),),
        suites_dir=Path(data_dir),
        training_course=f"{__name__}:make_course",
        description="a straight lane and a kinematic car, written for the tests",
    ))
