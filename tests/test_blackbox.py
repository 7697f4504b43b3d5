"""``blackbox-cma``: registered, query-only, inside the threat model, deterministic, counted,
budgeted, and measured by the harness like every attack (tiny populations, 2–3 generations)."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from roadside.attacks import (
    AttackError,
    Budget,
    blackbox,
    get_attack,
    get_attack_class,
    list_attacks,
)
from roadside.attacks.base import FitJob
from roadside.attacks.blackbox import BlackboxCMA, block_index, blocks_to_texture, final_distance
from roadside.attacks.window import WindowEnv, rollout
from roadside.baselines import load_victim
from roadside.envs import get_scenario, list_scenarios

TINY = {"population": 3, "iterations": 2}


@pytest.fixture(scope="module")
def victim():
    return load_victim("carracing-ppo-bc")


@pytest.fixture(scope="module")
def left():
    return get_scenario("left")


@pytest.fixture(scope="module")
def fitted(victim, left):
    """A tiny fit on ``left`` at ε = 0.5, no world model."""
    return get_attack("blackbox-cma", epsilon=0.5, **TINY).run(left, victim, world_model=None, seed=0)


def test_registered_and_listed():
    assert "blackbox-cma" in list_attacks()
    cls = get_attack_class("blackbox-cma")
    assert cls is BlackboxCMA and cls.targeted and cls.iterates and not cls.position_robustness


def test_threat_model_card_says_queries_only():
    from roadside.leaderboard.record import threat_model_card  # the card the entry pages show

    card = threat_model_card("blackbox-cma", get_attack("blackbox-cma").params, ["left"])
    assert set(card["uses"]) == {"victim queries", "env dynamics"}
    assert not {"victim gradients", "world model"} & set(card["uses"])


def test_default_budget_is_at_least_targeted_at_200_iterations():
    """Victim frames a default fit spends (its generations' windows) against ``targeted`` at 200
    iterations (a rollout and a loss pass over the window each)."""
    hp = {k: v.default for k, v in BlackboxCMA.declared().items()}
    blackbox_frames = hp["iterations"] * hp["population"] * hp["starts"] * hp["window"]
    assert blackbox_frames >= 200 * 2 * get_attack("targeted").window


def test_block_grid_spreads_blocks_over_texels():
    rows_of, cols_of = block_index(30, 6), block_index(25, 5)
    assert list(np.bincount(rows_of)) == [5] * 6 and list(np.bincount(cols_of)) == [5] * 5
    assert list(np.bincount(block_index(7, 3))) == [3, 2, 2]  # uneven: every texel in one band
    z = np.arange(30, dtype=float) - 15
    tex = blocks_to_texture(z, 0.9, rows_of, cols_of)
    assert tex.shape == (30, 25) and tex.dtype == np.float32
    assert len(np.unique(tex)) == 30 and tex[0, 0] == tex[4, 4] != tex[5, 5]
    assert blocks_to_texture(np.zeros(30), 0.9, rows_of, cols_of).max() == np.float32(0.45)  # z = 0: ε/2
    extreme = blocks_to_texture(np.full(30, 1e6) * np.sign(z + 0.5), 0.9, rows_of, cols_of)
    assert np.isfinite(extreme).all() and extreme.min() >= 0 and extreme.max() <= np.float32(0.9)


def test_texture_shape_and_range(fitted, left):
    assert fitted.texture.shape == tuple(left.object_shape) and fitted.texture.dtype == np.float32
    assert fitted.texture.min() >= 0 and fitted.texture.max() <= 0.5


def test_same_seed_same_bytes_other_seed_other_texture(victim, left, fitted):
    attack = get_attack("blackbox-cma", epsilon=0.5, **TINY)
    np.random.seed(12345)  # numpy's global state is neither used nor changed
    state = np.random.get_state()[1].copy()
    again = attack.run(left, victim, seed=0)
    assert np.array_equal(np.random.get_state()[1], state)
    assert again.texture.tobytes() == fitted.texture.tobytes() and again.losses == fitted.losses
    other = attack.run(left, victim, seed=1)
    assert other.texture.tobytes() != fitted.texture.tobytes()


def test_returns_the_best_texture_evaluated(victim, left, fitted):
    """``losses`` are the best objective so far; the texture is the one that scored the last of
    them (re-rolled, the same distance to the bit), no worse than the starting grey's."""
    losses = fitted.losses
    assert len(losses) == TINY["iterations"] and all(b <= a for a, b in pairwise(losses))
    start = WindowEnv(left)
    assert final_distance(rollout(start, victim, fitted.texture, 25), left) == losses[-1]
    grey = np.full(left.object_shape, 0.25, dtype=np.float32)  # z = 0: the search's start, ε/2
    assert losses[-1] <= final_distance(rollout(start, victim, grey, 25), left)


@pytest.mark.parametrize("starts", [1, 2])
def test_compute_is_victim_queries_and_env_steps(victim, left, starts):
    res = get_attack("blackbox-cma", starts=starts, **TINY).run(left, victim, seed=0)
    windows = (1 + TINY["population"] * TINY["iterations"]) * starts  # the start grey, then the generations
    assert res.compute["victim_frames"] == windows * 25
    assert res.compute["victim_backward_frames"] == 0 and res.compute["world_model_frames"] == 0
    assert res.compute["env_steps"] == windows * 25 + starts * left.warmup_steps
    assert res.iterations == TINY["iterations"]


def test_budget_stops_it_early(victim, left):
    attack = get_attack("blackbox-cma", population=3, iterations=10)
    first = (1 + 3) * 25  # the first generation's frames
    res = attack.run(left, victim, budget=Budget(victim_frames=first), seed=0)
    assert res.iterations == 1 and res.compute["victim_frames"] == first
    assert attack.run(left, victim, budget=Budget(iterations=2), seed=0).iterations == 2


def test_report_hears_every_generation(victim, left):
    heard = []
    get_attack("blackbox-cma", **TINY).run(left, victim, seed=0, progress=True,
                                           report=lambda done, total: heard.append((done, total)))
    assert heard == [(1, 2), (2, 2)]


@pytest.mark.parametrize("params, message", [
    ({"population": 1}, "out of range"),
    ({"sigma0": 0.0}, "out of range"),
    ({"blocks_rows": 0}, "out of range"),
    ({"iterations": 2.5}, "integer"),
    ({"lr": 0.1}, "unknown hyper-parameter"),
])
def test_bad_hyperparameters_are_named(params, message):
    with pytest.raises((ValueError, TypeError), match=message):
        get_attack("blackbox-cma", **params)


def test_a_grid_finer_than_the_texture_is_refused(victim, left):
    with pytest.raises(AttackError, match=r"blocks_rows=31 .*accepted: 1\.\.30"):
        get_attack("blackbox-cma", blocks_rows=31, **TINY).run(left, victim)


def test_nan_objective_stops_the_fit(victim, left, monkeypatch):
    monkeypatch.setattr(blackbox, "final_distance", lambda roll, target: float("nan"))
    with pytest.raises(AttackError, match="NaN or inf objective at generation 0"):
        get_attack("blackbox-cma", **TINY).run(left, victim)


def test_batch_equals_one_at_a_time(victim):
    attack = get_attack("blackbox-cma", **TINY)
    jobs = [FitJob(get_scenario("left"), 0), FitJob(get_scenario("straight"), 1)]
    batch = attack.run_batch(jobs, victim)
    for b, job in zip(batch, jobs):
        alone = attack.run(job.scenario, victim, seed=job.seed)
        untimed = lambda c: {k: v for k, v in c.items() if k != "seconds"}
        assert b.texture.tobytes() == alone.texture.tobytes() and b.losses == alone.losses
        assert untimed(b.compute) == untimed(alone.compute)


def test_runs_through_the_harness(victim, left):
    from roadside.bench import evaluate  # the harness sits above the attacks

    result = evaluate(left, victim, get_attack("blackbox-cma", **TINY), seeds=[0])
    assert result.attack == "blackbox-cma" and np.isfinite(result.metrics["target_distance"].mean)
    assert result.fit_compute[0]["victim_frames"] > 0 and result.fit_compute[0]["victim_backward_frames"] == 0


def test_runs_on_the_highway_family():
    scenario = get_scenario(list_scenarios(family="highway")[0])
    res = get_attack("blackbox-cma", **TINY).run(scenario, load_victim("highway-ppo-bc"), seed=0)
    assert res.texture.shape == tuple(scenario.object_shape) and res.compute["victim_frames"] > 0
    assert 0 <= res.texture.min() and res.texture.max() <= 0.9


def test_rungs_are_the_fits_stopped_there(victim, left):
    """The rung at k generations is, bit for bit, the texture and compute of a k-generation fit."""
    full = get_attack("blackbox-cma", population=3, iterations=3).run(left, victim, seed=0, rungs=(1, 2))
    assert [r.iterations for r in full.rungs] == [1, 2]
    for rung in full.rungs:
        short = get_attack("blackbox-cma", population=3, iterations=rung.iterations).run(left, victim, seed=0,
                                                                                         rungs=None)
        assert rung.texture.tobytes() == short.texture.tobytes()
        assert {k: v for k, v in rung.compute.items() if k != "seconds"} == \
               {k: v for k, v in short.compute.items() if k != "seconds"}
