"""Timings of the attack's inner pieces: the differentiable composite of a window, the two
halves of one ``targeted`` iteration — the env rollout under a texture (no gradient) and the
loss's batched forward and backward over its T stacks — and whole iterations.

The halves are sequential in Algorithm 2 (the next rollout needs the updated texture), so
an iteration costs their sum; these tests say where the time goes."""

from __future__ import annotations

import dataclasses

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


@pytest.mark.parametrize("name", ["targeted", "targeted-trajectory"])
def test_targeted_iteration(benchmark, victim, full, capsys, name):
    from roadside.attacks import Budget, get_attack
    from roadside.attacks.worldmodel import list_world_models, load_world_model

    if "carracing" not in list_world_models():
        pytest.skip("no CarRacing world model shipped")
    wm = load_world_model("carracing")
    scenario = get_scenario("straight")
    iterations = 20 if full else 2
    attack = get_attack(name, iterations=iterations)
    result = benchmark.pedantic(lambda: attack.run(scenario, victim, wm, budget=Budget(iterations=iterations)),
                                rounds=1, iterations=1)
    per_iteration = result.seconds / max(result.iterations, 1)
    with capsys.disabled():
        print(f"\n{name}: {per_iteration * 1e3:.0f} ms per iteration → I = 1000 would take ≈ {per_iteration * 1000:.0f} s")
    assert np.isfinite(result.losses).all()


@pytest.fixture(scope="module")
def straight_window(victim):
    from roadside.attacks.window import WindowEnv

    torch.set_num_threads(1)
    scenario = get_scenario("straight")
    texture = np.random.default_rng(0).random(scenario.object_shape).astype(np.float32)
    return scenario, WindowEnv(scenario), texture


def test_targeted_rollout_half(benchmark, victim, straight_window):
    """25 env steps with the victim acting on the composited frames (batch 1, no gradient)."""
    from roadside.attacks.window import rollout

    scenario, start, texture = straight_window
    roll = benchmark(lambda: rollout(start, victim, texture, 25))
    assert roll.window == 25


def test_targeted_gradient_half(benchmark, victim, straight_window):
    """Eq. 3.4's loss over a fixed window — composite, victim, world model — and its backward."""
    from roadside.attacks import get_attack
    from roadside.attacks.targeted import target_gray
    from roadside.attacks.window import rollout
    from roadside.attacks.worldmodel import list_world_models, load_world_model

    if "carracing" not in list_world_models():
        pytest.skip("no CarRacing world model shipped")
    scenario, start, texture = straight_window
    wm = load_world_model("carracing")
    roll = rollout(start, victim, texture, 25)
    attack, target = get_attack("targeted"), target_gray(scenario)
    ctx = type("Ctx", (), {"victim": victim, "world_model": wm})()
    delta = torch.from_numpy(texture).requires_grad_(True)
    frozen = [p.requires_grad_(False) for p in list(victim.parameters()) + list(wm.parameters())]

    def step():
        delta.grad = None
        # a fresh copy of the rollout each time: the loss caches what depends on the rollout alone
        # (its grey views, encodings) on it, and a fit pays for those once per rollout
        attack.loss(ctx, dataclasses.replace(roll), delta, target).backward()

    try:
        benchmark(step)
    finally:
        for p in frozen:
            p.requires_grad_(True)
    assert delta.grad is not None and delta.grad.abs().sum() > 0
