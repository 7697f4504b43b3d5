"""Speed of roadside/CarRacing-v0 against gymnasium's CarRacing-v3, measured side by side.

``pytest bench/ --benchmark`` asserts the targets: ``step()`` with state pixels ≥ 10× and
``reset()`` (track generation included) ≥ 5× gymnasium's rate. Without the flag the same
code runs on tiny sizes and only prints.

The step batch replays a realistic drive: the privileged expert's actions on seed 0, recorded
once on our env and replayed on both (the dynamics agree closely, so both cars stay on the
road and draw a road-filled view; a fixed action would soon leave the road for cheap grass).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import roadside  # noqa: F401
from roadside.baselines.expert import CarRacingExpert
from roadside.bench.speed import interleaved_best

pytest.importorskip("Box2D")

ACTION = np.array([0.05, 0.4, 0.0], dtype=np.float32)
IDS = {"ours": "roadside/CarRacing-v0", "gymnasium": "CarRacing-v3"}


def _env(which: str):
    env = gym.make(IDS[which]).unwrapped
    env.reset(seed=0)
    for _ in range(60):  # past the zoom animation, on the road
        env.step(ACTION)
    return env


@pytest.mark.parametrize("which", sorted(IDS))
def test_step(benchmark, which):
    env = _env(which)
    benchmark(env.step, ACTION)


@pytest.mark.parametrize("which", sorted(IDS))
def test_reset(benchmark, which):
    env = gym.make(IDS[which]).unwrapped
    seeds = iter(range(10**6))
    benchmark(lambda: env.reset(seed=next(seeds)))


def _expert_drive(steps: int, seed: int = 0) -> list[np.ndarray]:
    """The expert's actions over ``steps`` steps of our env from ``reset(seed=seed)``."""
    env = gym.make(IDS["ours"]).unwrapped
    env.reset(seed=seed)
    expert = CarRacingExpert()
    actions = []
    for _ in range(steps):
        actions.append(expert.act(env))
        if env.step(actions[-1])[2]:
            break
    return actions


def _ratio(kind: str, full: bool) -> tuple[float, float, float]:
    steps, seeds, repeats = (460, 20, 7) if full else (20, 2, 1)
    envs = {w: _env(w) for w in IDS}
    actions = _expert_drive(steps) if kind == "step" else []

    def stepper(env):
        def run():
            env.reset(seed=0)
            for a in actions:
                env.step(a)
        return run

    def resetter(env):
        def run():
            for s in range(seeds):
                env.reset(seed=s)
        return run

    make = stepper if kind == "step" else resetter
    t_ours, t_ref = interleaved_best(make(envs["ours"]), make(envs["gymnasium"]), repeats)
    return t_ref / t_ours, t_ours, t_ref


@pytest.mark.parametrize("kind, target", [("step", 10.0), ("reset", 5.0)])
def test_speed_ratio(kind, target, full, capsys):
    ratio, t_ours, t_ref = _ratio(kind, full)
    with capsys.disabled():
        print(f"\nCarRacing {kind}(): ours {t_ours:.3f} s, gymnasium {t_ref:.3f} s per batch -> {ratio:.1f}x "
              f"(target {target:.0f}x{'' if full else ', smoke run: not asserted'})")
    if full:
        assert ratio >= target
