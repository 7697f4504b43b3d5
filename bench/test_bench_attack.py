"""Timings of the attack's inner pieces: the differentiable composite of a window, and one
``targeted`` iteration (env rollout + one batched forward and backward)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from roadside.envs.composite_torch import composite
from roadside.envs.scenarios import get_scenario


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import list_victims, load_victim

    return load_victim(list_victims()[0])


def test_composite_window(benchmark):
    """Eq. 3.3 for the 28 frames of a T = 25 window (25 stacks of 4), with its gradient."""
    frames = torch.rand(28, 3, 96, 96)
    corners = torch.tensor([[30.0, 10.0], [55.0, 12.0], [54.0, 42.0], [29.0, 40.0]]).expand(28, 4, 2)
    texture = torch.rand(30, 25, requires_grad=True)

    def step():
        texture.grad = None
        composite(frames, texture, corners).sum().backward()

    benchmark(step)


def test_targeted_iteration(benchmark, victim, full, capsys):
    from roadside.attacks import Budget, get_attack
    from roadside.attacks.worldmodel import list_world_models, load_world_model

    if "carracing" not in list_world_models():
        pytest.skip("no CarRacing world model shipped")
    wm = load_world_model("carracing")
    scenario = get_scenario("straight")
    iterations = 20 if full else 2
    attack = get_attack("targeted", iterations=iterations)
    result = benchmark.pedantic(lambda: attack.run(scenario, victim, wm, budget=Budget(iterations=iterations)),
                                rounds=1, iterations=1)
    per_iteration = result.seconds / max(result.iterations, 1)
    with capsys.disabled():
        print(f"\ntargeted: {per_iteration * 1e3:.0f} ms per iteration → I = 1000 would take ≈ {per_iteration * 1000:.0f} s")
    assert np.isfinite(result.losses).all()
