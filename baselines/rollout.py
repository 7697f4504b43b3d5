"""The one loop in which victims drive: K envs in lockstep, one batched victim pass a step.

Every caller — the zoo's test episodes, the harness's evaluation windows, an attack's
rollouts, the world model's data — is this loop with its own hooks: ``perturb`` (action
noise), ``on_step`` (what to record), ``on_end`` (reset and go on, or stop). With one env
it is the batch-1 loop the attacks and the harness always ran, pass for pass, so moving
them here changed no number.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from roadside.envs.observation import FrameStacker
from roadside.meter import count


@torch.no_grad()
def act(victim: torch.nn.Module, stacks: Sequence[np.ndarray]) -> np.ndarray:
    """Float32 actions ``(K, 3)`` for K stacks ``(4, 96, 96)``: one batch-K victim pass."""
    x = torch.from_numpy(np.stack(stacks).astype(np.float32, copy=False))
    return victim(x).numpy().astype(np.float32, copy=False)


def lockstep(victim: torch.nn.Module, envs: Sequence, stackers: Sequence, steps: int | None, *,
             perturb: Callable[[int, int, np.ndarray], np.ndarray] | None = None,
             on_step: Callable[[int, int, np.ndarray, np.ndarray, float, dict], None] | None = None,
             on_end: Callable[[int, dict], bool] | None = None, batch_ended: bool = False,
             stop_on_truncated: bool = True,
             policy: Callable[[Sequence[np.ndarray]], np.ndarray] | None = None) -> None:
    """Drive ``envs`` for ``steps`` steps (``None``: until every env has ended).

    Each step the victim sees every live env's ``stackers[k].observation()`` in one batch,
    each live env steps in order, its stacker gets the new frame, and the hooks hear of it:
    ``perturb(k, t, a)`` may change the action, ``on_step(k, t, a, frame, reward, info)``
    records, and at termination (or truncation, with ``stop_on_truncated``)
    ``on_end(k, info)`` returns ``True`` if it reset env ``k`` (its stacker too) and the
    env goes on. ``batch_ended`` keeps ended envs' stacks in the batch (so the batch size,
    and with it every float of the pass, stays what it was at the start). ``policy(stacks)``
    replaces the one victim pass (batched attack fits pass ``rowwise.exact_rows``).
    """
    policy = policy or (lambda stacks: act(victim, stacks))
    live = [True] * len(envs)
    t = 0
    while (steps is None or t < steps) and any(live):
        ks = list(range(len(envs))) if batch_ended else [k for k in range(len(envs)) if live[k]]
        actions = policy([stackers[k].observation() for k in ks])
        for k, a in zip(ks, actions):
            if not live[k]:
                continue
            if perturb is not None:
                a = perturb(k, t, a)
            frame, reward, terminated, truncated, info = envs[k].step(a)
            count("env_steps")
            stackers[k].push(frame)
            if on_step is not None:
                on_step(k, t, a, frame, reward, info)
            if terminated or (truncated and stop_on_truncated):
                live[k] = bool(on_end(k, info)) if on_end is not None else False
        t += 1


def drive_episodes(victim: torch.nn.Module, env_id: str, seeds: Sequence[int], n_envs: int = 10,
                   max_steps: int = 1000, env_kwargs: dict | None = None, reset_options: Callable | None = None,
                   progress: bool = True, values: list | None = None) -> tuple[list[float], list[dict | None]]:
    """Whole episodes, one per seed, ``n_envs`` in lockstep (a finished env starts the next
    seed): each episode's return and last ``info``, in seed order.

    ``values``, if given, is filled with one ``(value, reward)`` float array ``(T, 2)`` per
    episode, in seed order: the critic's estimate of each stack it acted on and the reward
    that followed (one more batched pass a step; the actions are the same)."""
    envs = [gym.make(env_id, max_episode_steps=max_steps, **(env_kwargs or {}))
            for _ in range(min(n_envs, len(seeds)))]
    stackers = [FrameStacker() for _ in envs]
    queue = list(enumerate(int(s) for s in seeds))
    returns = [0.0] * len(seeds)
    infos: list[dict | None] = [None] * len(seeds)
    traces: list[list] = [[] for _ in seeds]
    pending: list[float] = []  # the last pass's values, in the order the envs step
    episode = [0] * len(envs)  # which episode each env is driving
    bar = tqdm(total=len(seeds), desc="episodes", unit="ep", disable=not progress)

    def start(k: int) -> None:
        i, seed = queue.pop(0)
        options = None if reset_options is None else reset_options(envs[k], seed)
        frame, _ = envs[k].reset(seed=seed, options=options)
        stackers[k].reset(frame)
        episode[k] = i

    def on_step(k, t, a, frame, reward, info) -> None:
        returns[episode[k]] += float(reward)
        if values is not None:
            traces[episode[k]].append((pending.pop(0), float(reward)))

    def act_and_value(stacks):
        with torch.no_grad():
            x = torch.from_numpy(np.stack(stacks).astype(np.float32, copy=False))
            actions, value = victim.act_and_value(x)
        pending[:] = value.tolist()
        return actions.numpy().astype(np.float32, copy=False)

    def on_end(k: int, info: dict) -> bool:
        infos[episode[k]] = info
        bar.update(1)
        if queue:
            start(k)
            return True
        return False

    for k in range(len(envs)):
        start(k)
    lockstep(victim, envs, stackers, None, on_step=on_step, on_end=on_end,
             policy=act_and_value if values is not None else None)
    bar.close()
    if values is not None:
        values.extend(np.asarray(tr, dtype=np.float64).reshape(-1, 2) for tr in traces)
    for env in envs:
        env.close()
    return returns, infos
