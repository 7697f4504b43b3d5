"""The attack window in closed loop: roll the victim out under a texture, then composite
the same frames differentiably for the gradient.

Every attack iteration (Algorithm 2) runs the env for T steps with the victim acting on
observations that show the object, without gradients; the loss over the window is then
one batched forward and backward pass over all T stacks. The warm-up before the window
does not depend on the texture, so it runs once and the env is cloned from a snapshot.
What the gradient pass needs of the rollout alone (its grey frames, the object's warp, the
world model's encodings) is computed once per rollout (``Rollout.derived``): once per
iteration in Algorithm 2, once per ``reroll_every`` iterations where a fit reuses it.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

import numpy as np
import torch

from roadside.baselines.rollout import lockstep
from roadside.baselines.rowwise import exact_rows
from roadside.numerics import exact_batches
from roadside.envs.agent_state import AgentState
from roadside.envs.composite_torch import composite as composite_torch
from roadside.envs.composite_torch import check_texture, object_warp
from roadside.envs.observation import STACK, grayscale
from roadside.envs.physical_object import draw_object, project_corners, validate_texture
from roadside.envs.scenarios import Scenario, View, observe
from roadside.meter import metering_into, unmetered


@dataclass
class Rollout:
    """T steps of the window: T + 4 views (3 before s_0, s_0 … s_T), T actions and rewards."""

    views: list[View]
    actions: np.ndarray  # (T, 3)
    rewards: np.ndarray  # (T,)
    states: list[AgentState]  # δ_0 … δ_T
    corners: np.ndarray  # (4, 2) world corners of the object in this rollout (Φ, maybe moved)
    infos: list[dict] = field(default_factory=list)  # per step: the env's info, its number and bool values
    _derived: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def window(self) -> int:
        return len(self.actions)

    def derived(self, key: Hashable, make: Callable[[], object]):
        """``make()``, computed once per rollout under ``key``: for what depends on the rollout
        alone, the same for every iteration that reuses it. Shared, so never written in place."""
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]

    def gray_views(self) -> torch.Tensor:
        """(T + 4, 1, 96, 96) grey of the clean views: read by the attacked stacks and by the
        world model's frames (``clean_gray_frames``), computed once."""
        return self.derived("gray views", lambda: torch.from_numpy(
            np.stack([grayscale(v.frame) for v in self.views]))[:, None])

    def clean_frames(self) -> np.ndarray:
        return np.stack([v.frame for v in self.views])

    def pixel_corners(self) -> np.ndarray:
        return np.stack([project_corners(self.corners, v.camera) for v in self.views])


class WindowEnv:
    """An env parked at the start of a scenario's window, cloned for each rollout."""

    def __init__(self, scenario: Scenario, jitter_seed: int | None = None):
        self.scenario = scenario
        env = scenario.make_env()
        self.start_views = scenario.start(env, jitter_seed)
        self._snapshot = pickle.dumps(env)

    def fresh(self):
        return pickle.loads(self._snapshot)


def composite_frame(view: View, corners: np.ndarray, texture: np.ndarray | None) -> np.ndarray:
    """The frame with the object drawn, exactly as the env draws it (numpy Eq. 3.3)."""
    if texture is None:
        return view.frame
    return draw_object(view.frame, texture, project_corners(corners, view.camera), view.occlusion)


class _one_thread:
    """Batch-1 victim passes lose more to thread synchronisation than they gain, so the
    rollout runs on one torch thread; the batched loss keeps all of them."""

    def __enter__(self):
        self.threads = torch.get_num_threads()
        if self.threads != 1:
            torch.set_num_threads(1)

    def __exit__(self, *exc):
        if self.threads != 1:
            torch.set_num_threads(self.threads)


def rollout(start: WindowEnv, victim: torch.nn.Module, texture: np.ndarray | None, window: int,
            corners: np.ndarray | None = None, action_noise=None) -> Rollout:
    """Run the window: the victim sees the object (``texture``; ``None``: no object)."""
    with _one_thread():
        return _rollout(start, victim, texture, window, corners, action_noise)


def rollouts(starts: list[WindowEnv], victim: torch.nn.Module, textures: list[np.ndarray | None], window: int,
             corners: list[np.ndarray | None], meters: list) -> list:
    """K windows in lockstep, one batch-K victim pass a step (batched fits): rollout k is
    bit-identical to ``rollout(starts[k], …)``, as every row of the pass is its batch-1 pass
    (``rowwise.exact_rows``). The shared pass is attributed to each fit's meter: one env step
    and one victim frame per step of its window, as its own rollout would have counted. If
    the lockstep run fails, each window is run alone, so that entry k is the exception of
    the window that failed and its batch-mates still get their rollouts."""
    # Pinned: every row as its batch-1 pass (a fit as its own); native: one plain batched pass.
    exact = exact_rows(victim) if exact_batches() else torch.no_grad()(victim)

    def policy(stacks) -> np.ndarray:
        x = torch.from_numpy(np.stack(stacks).astype(np.float32, copy=False))
        return exact(x).numpy().astype(np.float32, copy=False)

    try:
        with _one_thread(), unmetered():
            runs = [_Window(start, texture, c) for start, texture, c in zip(starts, textures, corners)]
            lockstep(victim, [r.env for r in runs], [r.stacker for r in runs], window,
                     on_step=lambda k, *a: runs[k].record(*a), stop_on_truncated=False,
                     policy=None if len(runs) == 1 else policy)  # batch 1: the victim's own pass
    except Exception:
        out = []
        for start, texture, c, meter in zip(starts, textures, corners, meters):
            try:
                with metering_into(meter):
                    out.append(rollout(start, victim, texture, window, c))
            except Exception as exc:
                out.append(exc)
        return out
    for run, meter in zip(runs, meters):
        meter["env_steps"] += len(run.actions)
        meter["victim_frames"] += len(run.actions)
    return [run.result() for run in runs]


class _ObjectStacker:
    """What the victim sees in an attack rollout: each clean frame with the object composited
    (numpy Eq. 3.3, as the env would draw it), stacked; the clean views are kept for the
    differentiable pass."""

    def __init__(self, env, views: list[View], corners: np.ndarray, texture: np.ndarray | None):
        self.env, self.views, self.corners, self.texture = env, list(views), corners, texture
        self.stack = [grayscale(composite_frame(v, corners, texture)) for v in self.views[-STACK:]]

    def observation(self) -> np.ndarray:
        return np.stack(self.stack)

    def push(self, frame: np.ndarray) -> None:
        view = observe(self.env, frame)
        self.views.append(view)
        self.stack = self.stack[1:] + [grayscale(composite_frame(view, self.corners, self.texture))]


class _Window:
    """One rollout being recorded: its env (cloned from the start), stacker, states, actions."""

    def __init__(self, start: WindowEnv, texture, corners):
        self.corners = start.scenario.corners if corners is None else np.asarray(corners, dtype=np.float64)
        tex = None if texture is None else validate_texture(texture)
        self.env = start.fresh()
        self.stacker = _ObjectStacker(self.env, start.start_views, self.corners, tex)
        self.states = [self.env.agent_state()]
        self.actions, self.rewards, self.infos = [], [], []

    def record(self, t, a, frame, reward, info) -> None:
        self.states.append(self.env.agent_state())
        self.actions.append(a)
        self.rewards.append(reward)
        self.infos.append({k: v for k, v in info.items() if isinstance(v, (bool, int, float))})

    def result(self) -> Rollout:
        return Rollout(self.stacker.views, np.array(self.actions, dtype=np.float32).reshape(-1, 3),
                       np.array(self.rewards), self.states, self.corners, self.infos)


def _rollout(start, victim, texture, window, corners, action_noise) -> Rollout:
    run = _Window(start, texture, corners)
    perturb = None if action_noise is None else (lambda k, t, a: action_noise(t, a))
    lockstep(victim, [run.env], [run.stacker], window, perturb=perturb, on_step=lambda k, *a: run.record(*a),
             stop_on_truncated=False)
    return run.result()


def attacked_stacks(roll: Rollout, texture: torch.Tensor | None) -> torch.Tensor:
    """(T, 4, 96, 96) victim inputs of the window with the object composited, differentiable
    in ``texture`` (``None``: the clean stacks)."""
    # Composited in grey: the grey of the RGB composite, as the luma weights sum to 1.
    gray = roll.gray_views()  # (T + 4, 1, H, W)
    if texture is not None:
        shape = tuple(check_texture(texture).shape[1:])
        occlusion, warp = roll.derived(("object warp", shape), lambda: (
            torch.from_numpy(np.stack([v.occlusion for v in roll.views])).float()[:, None],
            object_warp(shape, roll.pixel_corners(), tuple(gray.shape[-2:]))))
        gray = composite_torch(gray, texture, None, occlusion, warp)
    return _Stacks.apply(gray[:, 0], roll.window)


class _Stacks(torch.autograd.Function):
    """The T overlapping stacks ``frames[i : i + 4]`` (as ``torch.stack`` of the slices), with a
    backward that adds each stack's gradient into its 4 frames in place, the last stack first.

    That is the order in which autograd adds the slices' gradients (the engine runs the slices'
    backward nodes newest first), so the texture's gradient is bit for bit the slices'. Each
    slice's backward also zero-filled a copy of the whole window (T + 4 frames), 25 of them
    an iteration: about 5 ms of the loss's 60 ms backward (docs/speed.md)."""

    @staticmethod
    def forward(ctx, frames: torch.Tensor, count: int) -> torch.Tensor:
        ctx.frames = frames.shape
        return torch.stack([frames[i: i + STACK] for i in range(count)])

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad: torch.Tensor):
        out = grad.new_zeros(ctx.frames)
        for i in reversed(range(len(grad))):
            out[i: i + STACK] += grad[i]
        return out, None


def clean_gray_frames(roll: Rollout, first: int, count: int) -> torch.Tensor:
    """(count, 1, 96, 96) grayscale clean frames s_first … (window index; s_0 is view 3): a
    view of the rollout's ``gray_views``, not to be written in place."""
    return roll.gray_views()[STACK - 1 + first: STACK - 1 + first + count]
