"""The attack API, the registry and entry points, the README example, and each built-in
attack on a tiny budget."""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from roadside.attacks import Attack, AttackError, Budget, get_attack, list_attacks, load_plugins, plugin_errors
from roadside.attacks import registry
from roadside.envs.scenarios import get_scenario

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import list_victims, load_victim

    return load_victim(list_victims()[0])


@pytest.fixture(scope="module")
def world_model():
    from roadside.attacks.worldmodel import list_world_models, load_world_model

    if "carracing" not in list_world_models():
        pytest.skip("no CarRacing world model shipped")
    return load_world_model("carracing")


def test_builtins_are_registered():
    assert {"random", "targeted", "untargeted", "targeted-eot", "targeted-trajectory"} <= set(list_attacks())


@pytest.mark.parametrize(
    "params, message",
    [
        ({"epsilon": 0.0}, "out of range"),
        ({"epsilon": 1.5}, "out of range"),
        ({"window": 0}, "out of range"),
        ({"iterations": 0}, "out of range"),
        ({"lr": float("nan")}, "finite"),
        ({"step_size": 0.1}, "unknown hyper-parameter"),
        ({"window": 2.5}, "integer"),
    ],
)
def test_bad_hyperparameters_are_named(params, message):
    with pytest.raises((ValueError, TypeError), match=message):
        get_attack("targeted", **params)


def test_unknown_attack_lists_known_ones():
    with pytest.raises(KeyError, match="known: .*random"):
        get_attack("nope")


def test_window_longer_than_scenario_is_rejected(victim):
    with pytest.raises(ValueError, match="longer than scenario"):
        get_attack("untargeted", window=31).run(get_scenario("straight"), victim)


def test_budget_validation():
    with pytest.raises(ValueError, match="iterations"):
        Budget(iterations=0)


class _NaNAttack(Attack):
    name = "nan-test"

    def fit(self, ctx):
        return torch.full(ctx.scenario.object_shape, float("nan"))


def test_nan_texture_stops_with_an_error(victim):
    with pytest.raises(AttackError, match="NaN"):
        _NaNAttack().run(get_scenario("straight"), victim)


def test_base_class_restores_victim_mode_and_seeds(victim):
    victim.train()
    a = get_attack("random").run(get_scenario("straight"), victim, seed=3).texture
    assert victim.training  # restored
    victim.eval()
    b = get_attack("random").run(get_scenario("straight"), victim, seed=3).texture
    c = get_attack("random").run(get_scenario("straight"), victim, seed=4).texture
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (30, 25) and 0 <= a.min() and a.max() <= 1


def _readme_example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- example: my_attacks.py -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README lost its 'Writing an attack' example"
    return m.group(1)


def test_readme_example_runs_through_an_entry_point(tmp_path, victim, monkeypatch):
    code = _readme_example()
    assert len(code.strip().splitlines()) <= 30
    (tmp_path / "my_attacks.py").write_text(code)
    (tmp_path / "broken_attacks.py").write_text("raise ImportError('this plugin is broken on purpose')\n")
    dist = tmp_path / "my_attacks-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-attacks\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent("""
        [roadside.attacks]
        checkerboard = my_attacks:Checkerboard
        broken = broken_attacks:Broken
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(UserWarning, match="'broken'"):
        load_plugins(force=True)
    try:
        assert "checkerboard" in list_attacks()
        assert "broken" in plugin_errors() and "broken on purpose" in plugin_errors()["broken"]
        with pytest.raises(KeyError, match="plugin failed"):
            get_attack("broken")
        result = get_attack("checkerboard", square=3, epsilon=0.5).run(get_scenario("straight"), victim)
        expected = ((np.arange(30)[:, None] // 3 + np.arange(25)[None, :] // 3) % 2) * 0.5
        np.testing.assert_allclose(result.texture, expected)
        with pytest.raises(ValueError, match="square"):
            get_attack("checkerboard", square=0)
    finally:
        registry._REGISTRY.pop("checkerboard", None)
        registry._PLUGIN_ERRORS.clear()
        sys.modules.pop("my_attacks", None)


def test_untargeted_tiny_budget_increases_action_deviation(victim):
    attack = get_attack("untargeted", iterations=3, lr=0.05)
    res = attack.run(get_scenario("straight"), victim, budget=Budget(iterations=3), seed=0)
    assert res.iterations == 3 and len(res.losses) == 3
    assert res.losses[-1] <= res.losses[0]  # the loss is minus the deviation
    assert res.texture.max() <= 0.9 + 1e-6


@pytest.mark.parametrize("name", ["targeted", "targeted-eot", "targeted-trajectory"])
def test_targeted_tiny_budget(victim, world_model, name):
    res = get_attack(name, iterations=2, lr=0.05).run(get_scenario("left"), victim, world_model,
                                                     budget=Budget(iterations=2), seed=1)
    assert res.iterations == 2 and np.isfinite(res.losses).all()
    assert res.texture.shape == (30, 25) and res.texture.min() >= 0 and res.texture.max() <= 0.9 + 1e-6


def test_targeted_without_world_model_is_a_clear_error(victim):
    with pytest.raises(AttackError, match="world model"):
        get_attack("targeted", iterations=1).run(get_scenario("left"), victim, None)


def test_budget_seconds_stops_early(victim):
    res = get_attack("untargeted", iterations=1000).run(get_scenario("straight"), victim,
                                                         budget=Budget(iterations=1000, seconds=0.5))
    assert res.iterations < 1000


def test_on_straight_only_the_carried_gradient_steers_the_way_the_closed_loop_goes(victim, world_model):
    """Why ``targeted-trajectory`` exists. On ``straight`` the real env says: steer right over
    the window and Eq. 3.4's loss falls (finite differences, the env re-run). Algorithm 2's
    gradient, blind to the later states, says the opposite; the carried one agrees."""
    from roadside.attacks import gradient_check as diagnose
    from roadside.attacks.targeted import Targeted, TargetedTrajectory, target_gray
    from roadside.attacks.window import WindowEnv, rollout

    scenario = get_scenario("straight")
    start, target = WindowEnv(scenario), target_gray(scenario)
    frozen = [p.requires_grad_(False) for p in list(victim.parameters()) + list(world_model.parameters())]
    try:
        clean = rollout(start, victim, None, scenario.window)
        real = diagnose.closed_loop_derivative(start, victim, target, scenario.window, 0, 0.1)
        one_step = diagnose.model_derivatives(Targeted, clean, world_model, target)[0]
        along = diagnose.model_derivatives(TargetedTrajectory, clean, world_model, target)[0]
    finally:
        for p in frozen:
            p.requires_grad_(True)
    assert real < 0  # steering right brings the view nearer the target view
    assert one_step > 0 and along < 0


def test_a_fit_counts_its_compute_and_a_victim_frame_budget_stops_it():
    """The context counts env steps, victim frames (forward and backpropagated) and
    world-model frames; a budget in victim frames ends the fit when it is spent."""
    import math

    from roadside.attacks import Budget, get_attack
    from roadside.attacks.worldmodel import load_world_model
    from roadside.baselines import load_victim
    from roadside.envs.scenarios import get_scenario

    scenario, victim, wm = get_scenario("left"), load_victim("carracing-ppo-bc"), load_world_model("carracing")
    res = get_attack("targeted", iterations=3).run(scenario, victim, wm, seed=0)
    c = res.compute
    # Per iteration: a 25-step rollout (25 batch-1 victim passes, 25 env steps), then one
    # batched pass over the window's 25 stacks, backpropagated, through the world model.
    assert c["iterations"] == 3 and c["victim_frames"] == 3 * (25 + 25)
    assert c["victim_backward_frames"] == 3 * 25 and c["world_model_frames"] == 3 * (25 + 25)
    assert c["env_steps"] == scenario.warmup_steps + 3 * 25
    budgeted = get_attack("targeted", iterations=10).run(scenario, victim, wm, seed=0,
                                                          budget=Budget(victim_frames=100))
    assert budgeted.iterations == 2 and budgeted.compute["victim_frames"] == 100
    assert get_attack("random").run(scenario, victim, seed=0).compute["victim_frames"] == 0
    with pytest.raises(ValueError, match="budget victim_frames=0 is not accepted"):
        Budget(victim_frames=0)
    assert math.isinf(Budget().victim_frames)
