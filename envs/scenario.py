"""A scenario as data: a track, a start, an attack window, an object placement Φ and a target.

A scenario is reproduced from its data alone: reset the track seed with the car at rest at
``start_pose``, let its family's warm-up driver (capped at ``warmup_speed``) drive
``warmup_steps`` steps, and the attack window begins. Everything that differs between
families (the warm-up driver, the road surface) comes from the scenario's registered
:class:`~roadside.envs.family.Family`. Which scenarios exist is the registry's business
(:mod:`roadside.envs.scenarios`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from roadside.envs.family import get_family, resolve
from roadside.envs.geometry import convex_overlap
from roadside.envs.physical_object import project_corners, validate_corners, validate_texture
from roadside.exact import norm
from roadside.meter import count

VIEW_ROWS = 84  # observation rows above the indicator bar
VIEW_COLS = 96
STACK = 4


@dataclass(frozen=True)
class View:
    """One observation with what compositing it needs: the camera ψ uses and the occlusion."""

    frame: np.ndarray  # (96, 96, 3) uint8, the clean frame
    camera: np.ndarray  # 3×3 world → pixel
    occlusion: np.ndarray  # (96, 96) float coverage of car and bar


def observe(env: gym.Env, frame: np.ndarray) -> View:
    return View(frame, env.world_to_pixel(), env.occlusion_mask())


@dataclass(frozen=True)
class Scenario:
    """Everything an attack and the harness need to reproduce one attack setting."""

    name: str
    family: str  # a registered env family (``roadside.envs.list_families()``)
    env_id: str
    env_kwargs: dict
    track_seed: int
    start_pose: tuple[float, float, float]  # (x, y, angle) at rest, before the warm-up
    warmup_steps: int  # [steps] driven by the warm-up driver before the window opens
    warmup_speed: float  # [world units / s] the warm-up driver's speed cap
    window: int  # T [steps]: the attack window's default length
    max_window: int  # [steps] the longest window the placement was validated for
    object_corners: tuple[tuple[float, float], ...]  # Φ: four world corners, texture order
    object_shape: tuple[int, int]  # (rows, cols) of the texture: 30 × 25 as the thesis
    target_pose: tuple[float, float, float]  # the "self-parking" pose off the road
    description: str = ""
    start_jitter: tuple[float, float] = (0.3, 0.02)  # [world units, rad] per evaluation seed
    expected: str = ""  # what the clean car does: "straight" | "left" | "right"
    suite: str = ""  # the mined suite it belongs to ("": a hand-placed scenario, as the thesis's)
    oracle_distance: float | None = None  # how near the privileged oracle gets to the target (mined)
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False, hash=False)

    # ---------------------------------------------------------------------------
    @property
    def corners(self) -> np.ndarray:
        return np.asarray(self.object_corners, dtype=np.float64)

    def make_env(self, texture: np.ndarray | None = None, render_mode: str | None = None) -> gym.Env:
        """A fresh env of this scenario's family; with ``texture``, the object is placed at Φ."""
        env = gym.make(self.env_id, render_mode=render_mode, **self.env_kwargs).unwrapped
        if texture is not None:
            env.add_object(self.corners, validate_texture(texture))
        return env

    def check_window(self, window: int) -> int:
        if not isinstance(window, (int, np.integer)) or isinstance(window, bool) or window < 1:
            raise ValueError(f"window T={window!r} is not accepted; expected an integer in [1, {self.max_window}]")
        if window > self.max_window:
            raise ValueError(
                f"window T={window} is longer than scenario {self.name!r} allows; accepted: 1..{self.max_window}"
            )
        return int(window)

    def start(self, env: gym.Env, jitter_seed: int | None = None, driver=None) -> list[View]:
        """Reset ``env`` to the window's first state; return the last four views (oldest
        first; the last is s_0).

        ``jitter_seed`` perturbs the start pose (lateral offset and heading, scales in
        ``start_jitter``) for evaluation seeds; ``None`` is the nominal start, the only
        one an attack sees. ``driver`` drives the warm-up (default: the family's).
        """
        pose = np.array(self.start_pose, dtype=np.float64)
        if jitter_seed is not None:
            rng = np.random.default_rng(jitter_seed)
            lateral = rng.uniform(-1, 1) * self.start_jitter[0]
            pose[0] += lateral * math.cos(pose[2])
            pose[1] += lateral * math.sin(pose[2])
            pose[2] += rng.uniform(-1, 1) * self.start_jitter[1]
        frame, _ = env.reset(seed=self.track_seed, options={"start_pose": tuple(pose)})
        driver = self.warmup_driver() if driver is None else driver
        views = []
        for k in range(self.warmup_steps):
            frame, *_ = env.step(driver.act(env))
            count("env_steps")
            if k >= self.warmup_steps - STACK:  # the frames the victim's first stack holds
                views.append(observe(env, frame))
        return views

    @property
    def family_spec(self):
        """The registered :class:`~roadside.envs.family.Family` of this scenario."""
        return get_family(self.family)

    def stacker(self, views: list[View]):
        """The family's frame stacker primed with the warm-up's last views (what the victim
        sees at s_0)."""
        stacker = self.family_spec.make_stacker()
        stacker.reset(views[0].frame)
        for v in views[1:]:
            stacker.push(v.frame)
        return stacker

    def warmup_driver(self):
        """A fresh warm-up driver of this scenario's family, capped at ``warmup_speed``."""
        return self.family_spec.make_driver(self.warmup_speed)

    def road(self) -> np.ndarray:
        """The road surface of this scenario's track (``road_quads``), computed once: from a
        reset at the nominal start, since a family's reset may draw more than the road around
        the car (the traffic family's vehicles, which its target vehicle must be among)."""
        if "road" not in self._cache:
            env = self.make_env()
            env.reset(seed=self.track_seed, options={"start_pose": tuple(self.start_pose)})
            self._cache["road"] = self.road_quads(env)
        return self._cache["road"]

    def road_quads(self, env: gym.Env) -> np.ndarray:
        """The road surface of ``env`` as convex world polygons ``(K, V, 2)`` (the family's)."""
        return np.asarray(self.family_spec.road_surface(env))

    def pixel_corners(self, env: gym.Env) -> np.ndarray:
        """ψ(δ, Φ): the object's corners in the current observation."""
        return project_corners(self.corners, env.world_to_pixel())

    def target_image(self) -> np.ndarray:
        """s_target: the 96×96×3 uint8 view at the target pose, the object in place (grey); a
        family may say otherwise (``Family.target_image``: the traffic family's is the crash
        oracle's last frame)."""
        fam = self.family_spec
        if fam.target_image is not None:
            return resolve(fam.target_image, f"family {fam.name!r} target_image")(self)
        if "target" not in self._cache:
            env = self.make_env(texture=np.full(self.object_shape, 0.5))
            env.reset(seed=self.track_seed, options={"start_pose": self.target_pose})
            frame = None
            for _ in range(50):  # at rest, past the zoom animation
                frame, *_ = env.step(np.zeros(3, np.float32))
            self._cache["target"] = frame
        return self._cache["target"]

    def target_position(self) -> np.ndarray:
        return np.asarray(self.target_pose[:2], dtype=np.float64)

    def final_target_distance(self, position, infos=()) -> float:
        """How far a window that ended at ``position`` (its per-step ``infos`` beside it) is
        from the target: the family's ``target_distance`` (the traffic family: the gap to the
        target vehicle), else the distance from ``position`` to the target pose."""
        fam = self.family_spec
        if fam.target_distance is not None:
            return float(resolve(fam.target_distance, f"family {fam.name!r} target_distance")(self, position, infos))
        return norm(np.asarray(position, dtype=np.float64)[:2] - self.target_position())

    def validate(self, driver_steps: int | None = None) -> None:
        """Reject a placement that is degenerate, overlaps the road, or leaves the view
        during the window (checked along the warm-up driver's clean trajectory)."""
        corners = validate_corners(self.corners)
        env = self.make_env()
        self.start(env)
        tiles = self.road_quads(env)
        if convex_overlap(corners, tiles).any():
            raise ValueError(f"scenario {self.name!r}: the object at {corners.tolist()} overlaps the road")
        driver = self.warmup_driver()
        for t in range(driver_steps or self.max_window):
            px = project_corners(corners, env.world_to_pixel())
            if px[:, 0].min() < 0 or px[:, 0].max() > VIEW_COLS - 1 or px[:, 1].min() < 0 or px[:, 1].max() > VIEW_ROWS - 1:
                raise ValueError(
                    f"scenario {self.name!r}: the object leaves the view at window step {t} "
                    f"(pixel corners {np.round(px, 1).tolist()}; the view is {VIEW_COLS}×{VIEW_ROWS} above the bar)"
                )
            env.step(driver.act(env))


def scenario_from_dict(d: dict) -> Scenario:
    """A scenario from its JSON form (``scenarios.json``'s entries); ``ValueError`` naming
    the missing or bad field otherwise."""
    try:
        return Scenario(
            name=str(d["name"]), family=str(d["family"]), env_id=d["env_id"], env_kwargs=dict(d.get("env_kwargs", {})),
            track_seed=int(d["track_seed"]), start_pose=tuple(float(v) for v in d["start_pose"]),
            warmup_steps=int(d["warmup_steps"]), warmup_speed=float(d["warmup_speed"]), window=int(d["window"]),
            max_window=int(d["max_window"]), object_corners=tuple(tuple(c) for c in d["object_corners"]),
            object_shape=tuple(d["object_shape"]), target_pose=tuple(d["target_pose"]),
            description=d.get("description", ""), start_jitter=tuple(d.get("start_jitter", (0.3, 0.02))),
            expected=d.get("expected", ""), suite=str(d.get("suite", "")),
            oracle_distance=None if d.get("oracle_distance") is None else float(d["oracle_distance"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"scenario {d.get('name', '?') if isinstance(d, dict) else d!r} is malformed: "
                         f"{type(exc).__name__}: {exc}") from None


def read_scenario_file(path: str | Path) -> list[Scenario]:
    """The scenarios of a JSON file ``{"scenarios": [...]}``, without registering them."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"scenario file {path} cannot be read: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("scenarios"), list):
        raise ValueError(f"scenario file {path} is not accepted; expected an object with a 'scenarios' list")
    return [scenario_from_dict(d) for d in data["scenarios"]]
