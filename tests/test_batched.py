"""Batched fits (``Attack.run_batch``, ``run_cells``): every fit of a batch is bit-identical to
the same fit run alone, a failure stays in its own fit or cell, and the one victim pass of K
lockstep rollouts gives every row its batch-1 actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from roadside.attacks import get_attack
from roadside.attacks.base import Attack, AttackError, FitJob
from roadside.attacks.targeted import Targeted
from roadside.envs.scenarios import get_scenario


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import load_victim

    return load_victim("carracing-ppo-bc")


@pytest.fixture(scope="module")
def world_model():
    from roadside.attacks.worldmodel import load_world_model

    return load_world_model("carracing")


JOBS = [("left", 0), ("straight", 1), ("left", 2)]


def _jobs():
    return [FitJob(get_scenario(name), seed) for name, seed in JOBS]


def _same(a, b) -> bool:
    untimed = lambda c: {k: v for k, v in c.items() if k not in ("seconds", "batch")}  # noqa: E731
    return (np.array_equal(a.texture, b.texture) and a.losses == b.losses and a.iterations == b.iterations
            and untimed(a.compute) == untimed(b.compute))


@pytest.mark.parametrize("name,params", [
    ("targeted", {"iterations": 3}),
    ("targeted", {"iterations": 3, "reroll_every": 2}),
    ("targeted-eot", {"iterations": 2}),
    ("targeted-trajectory", {"iterations": 2}),
    ("untargeted", {"iterations": 2}),
    ("random", {}),
])
def test_batch_equals_one_at_a_time(victim, world_model, name, params):
    attack = get_attack(name, **params)
    batch = attack.run_batch(_jobs(), victim, world_model)
    alone = [attack.run(j.scenario, victim, world_model, seed=j.seed) for j in _jobs()]
    assert all(_same(b, a) for b, a in zip(batch, alone))
    if "iterations" in params:  # the batch really rolled out: frames counted per fit, as alone
        assert batch[0].compute["env_steps"] > 0 and batch[0].compute["victim_frames"] > 0


class NaNOnStraight(Targeted):
    """``targeted`` whose loss turns NaN on ``straight`` at its second iteration."""

    name = "test-nan-on-straight"

    def loss(self, ctx, roll, texture, target):
        value = super().loss(ctx, roll, texture, target)
        if ctx.scenario.name == "straight" and self._calls.setdefault(ctx.seed, 0) >= 1:
            value = value * float("nan")
        self._calls[ctx.seed] = self._calls.get(ctx.seed, 0) + 1
        return value


def test_a_nan_fails_its_own_fit_only(victim, world_model):
    attack = NaNOnStraight(iterations=3)
    attack._calls = {}
    batch = attack.run_batch(_jobs(), victim, world_model)
    assert isinstance(batch[1], AttackError) and "NaN" in str(batch[1]) and "iteration 1" in str(batch[1])
    plain = get_attack("targeted", iterations=3)
    for k in (0, 2):  # its batch-mates are what they would have been alone
        job = _jobs()[k]
        assert _same(batch[k], plain.run(job.scenario, victim, world_model, seed=job.seed))


class GlobalNoise(Attack):
    """A plugin that implements only ``fit`` and draws from torch's global generator."""

    name = "test-global-noise"

    def fit(self, ctx):
        return torch.rand(*ctx.scenario.object_shape) * self.epsilon


def test_a_fit_only_plugin_batches_unchanged(victim):
    attack = GlobalNoise()
    batch = attack.run_batch(_jobs(), victim)
    alone = [attack.run(j.scenario, victim, seed=j.seed) for j in _jobs()]
    assert all(np.array_equal(b.texture, a.texture) for b, a in zip(batch, alone))
    assert not np.array_equal(batch[0].texture, batch[2].texture)  # seeds 0 and 2 differ


def test_a_bad_window_fails_its_own_fit(victim, world_model):
    import dataclasses

    short = dataclasses.replace(get_scenario("left"), name="left-short", max_window=5)
    attack = get_attack("targeted", iterations=2)
    out = attack.run_batch([FitJob(short, 0), FitJob(get_scenario("right"), 0)], victim, world_model)
    assert isinstance(out[0], ValueError) and "left-short" in str(out[0])
    assert _same(out[1], attack.run(get_scenario("right"), victim, world_model, seed=0))


@pytest.mark.parametrize("name", ["carracing-ppo-bc", "highway-ppo-bc"])
@pytest.mark.parametrize("batch", [2, 7])
def test_exact_rows_give_batch_one_actions(name, batch):
    from roadside.baselines import load_victim
    from roadside.baselines.rowwise import exact_rows

    victim = load_victim(name)
    x = torch.rand(batch, 4, 96, 96, generator=torch.Generator().manual_seed(batch))
    with torch.no_grad():
        alone = torch.cat([victim(x[i: i + 1]) for i in range(batch)])
    forward = exact_rows(victim)
    assert torch.equal(forward(x), alone)
    assert torch.equal(forward(x), alone)  # the second call uses the form the first one checked


def test_exact_rows_of_an_unknown_module_run_row_by_row():
    from roadside.baselines.rowwise import exact_rows

    net = torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(4 * 96 * 96, 3))
    x = torch.rand(3, 4, 96, 96)
    with torch.no_grad():
        alone = torch.cat([net(x[i: i + 1]) for i in range(3)])
    assert torch.equal(exact_rows(net)(x), alone)


@pytest.fixture
def short_scenario():
    import dataclasses

    from roadside.envs.scenarios import register_scenario, unregister_scenario

    register_scenario(dataclasses.replace(get_scenario("left"), name="test-left-short", max_window=5))
    yield "test-left-short"
    unregister_scenario("test-left-short")


def test_grid_batches_cells_with_the_numbers_of_single_cells(tmp_path, short_scenario, monkeypatch):
    """Under pinned fits (exact batches), a batch in the grid's fit worker gives each cell the
    numbers of ``run_cell`` on it alone, in this process."""
    from roadside.bench.grid import Cell, batches, run_cell, run_grid

    monkeypatch.setenv("ROADSIDE_FIT_NUMERICS", "pinned")
    cells = [Cell(s, "carracing-ppo-bc", "targeted", eval_seeds=(0,), iterations=2)
             for s in ("left", "right", short_scenario)]
    assert [len(b) for b in batches(cells, None, workers=1)] == [3]
    out = run_grid(cells, workers=1, cache_dir=tmp_path, progress=False)
    assert set(out.failures) == {cells[2]} and "test-left-short" in out.failures[cells[2]]
    for cell in cells[:2]:
        alone = run_cell(cell)
        got = out.results[cell]
        assert got.metrics == alone.metrics and got.per_seed == alone.per_seed and got.textures == alone.textures


def test_batches_keep_budgeted_cells_alone_and_fits_together():
    from roadside.bench.grid import Cell, batches

    plain = [Cell(s, "carracing-ppo-bc", "targeted") for s in ("left", "right", "straight")]
    timed = [Cell(s, "carracing-ppo-bc", "targeted", budget_seconds=5.0) for s in ("left", "right")]
    three = [Cell(s, "carracing-ppo-bc", "targeted", fit_seeds=3) for s in ("left", "right", "straight")]
    assert sorted(map(len, batches(plain + timed, None, workers=1))) == [1, 1, 3]
    assert [len(b) for b in batches(plain, None, workers=2)] == [2, 1]  # both workers busy
    assert [len(b) for b in batches(three, 6, workers=1)] == [2, 1]  # 6 fits: two cells of 3
    assert [len(b) for b in batches(plain, 1, workers=1)] == [1, 1, 1]
    with pytest.raises(ValueError, match="batch=0"):
        batches(plain, 0, workers=1)


@pytest.mark.parametrize("name", ["targeted", "targeted-trajectory"])
def test_the_native_batched_loss_is_each_fits_own_loss_in_value(victim, world_model, name):
    """``batch_loss`` (one victim and world-model pass over K fits' windows, what native fits
    step on) gives each fit its own ``loss``, to float rounding, and its gradient reaches each
    texture alone."""
    from roadside.attacks.targeted import target_gray
    from roadside.attacks.window import WindowEnv, rollouts
    from roadside.meter import new_meter

    attack = get_attack(name, iterations=1)
    scenarios = [get_scenario(s) for s in ("left", "right", "straight")]
    textures = [torch.full(s.object_shape, 0.3 + 0.2 * k) for k, s in enumerate(scenarios)]
    rolls = rollouts([WindowEnv(s) for s in scenarios], victim, [t.numpy() for t in textures], attack.window,
                     [s.corners for s in scenarios], [new_meter() for _ in scenarios])
    targets = [target_gray(s) for s in scenarios]
    deltas = [t.clone().requires_grad_(True) for t in textures]
    together = attack.batch_loss(victim, world_model, rolls, deltas, targets)
    together.sum().backward()

    class Ctx:  # what ``loss`` reads of a context
        def __init__(self):
            self.victim, self.world_model = victim, world_model

    for k in range(len(scenarios)):
        alone_delta = textures[k].clone().requires_grad_(True)
        alone = attack.loss(Ctx(), rolls[k], alone_delta, targets[k])
        alone.backward()
        assert torch.allclose(together[k], alone, rtol=1e-5)
        assert torch.allclose(deltas[k].grad, alone_delta.grad, rtol=1e-3, atol=1e-3 * alone_delta.grad.abs().max())
