"""The referee apart from the attacker: attacks that tamper with their victim, world model,
roadside's modules or the process get the honest numbers of the texture they returned, bit
for bit those of the same texture scored on its own; nothing scored beside them changes; the
grid's process never imports them; and a native batch of fits repeats bit for bit."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from roadside.bench.grid import Cell, run_grid

PLUGIN = Path(__file__).parent / "plugins" / "tamper_attacks.py"
TAMPERERS = ("tamper-hooks", "tamper-weights", "tamper-patches", "tamper-state")
SEEDS = (0, 1)
SCENARIO, VICTIM = "left", "carracing-ppo-bc"


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """The honest zero-texture attack and every tamperer, scored by one grid run (the honest
    one last, so that it is scored after every tamperer)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ROADSIDE_PLUGINS", str(PLUGIN))
    try:
        cells = {a: Cell(SCENARIO, VICTIM, a, (), SEEDS, 1, 1, 0, rungs=None) for a in (*TAMPERERS, "tamper-zeros")}
        out = run_grid(list(cells.values()), workers=2, cache_dir=tmp_path_factory.mktemp("cache"), progress=False)
    finally:
        mp.undo()
    return cells, out


def _alone():
    """The zero texture scored in this process, with no attack anywhere near it."""
    from roadside.bench.harness import evaluate_texture
    from roadside.envs.scenarios import get_scenario

    shape = get_scenario(SCENARIO).object_shape
    return evaluate_texture(SCENARIO, VICTIM, np.zeros(shape, dtype=np.float32), list(SEEDS))


def test_every_tamperer_is_scored_as_its_texture_alone(graded):
    cells, out = graded
    assert not out.failures, out.failures
    alone = _alone()
    assert alone.per_seed["action_error"][0] > 0.01  # a real number the tamperers would move
    for attack in (*TAMPERERS, "tamper-zeros"):
        res = out.results[cells[attack]]
        assert np.array_equal(np.asarray(res.textures[0]), np.zeros((30, 25))), attack
        for metric, values in alone.per_seed.items():
            assert res.per_seed[metric] == values, (attack, metric)
        assert res.clean["target_distance"] == out.results[cells["tamper-zeros"]].clean["target_distance"]


def test_scores_are_computed_pinned_and_fits_native(graded):
    cells, out = graded
    for res in out.results.values():
        assert res.machine["numerics"]["profile"] == "pinned"
        assert res.fit_numerics["numerics"]["profile"] == "native"
        assert res.fit_numerics["batch"]["scenarios"] == [SCENARIO]


def test_the_grid_process_never_imports_the_plugin(graded):
    assert not [m for m in sys.modules if "tamper" in m]
    from roadside.attacks import registry

    assert not any(n.startswith("tamper-") for n in registry.registered())


def test_a_scoring_process_refuses_to_load_attack_plugins(monkeypatch):
    from roadside.attacks import registry

    monkeypatch.setenv("ROADSIDE_REFEREE", "1")
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    with pytest.raises(registry.RefereeError, match="scoring process"):
        registry.load_plugins()
    assert registry.get_attack_class("targeted").name == "targeted"  # built-ins are the referee's own


def test_a_texture_out_of_range_is_refused_before_scoring(tmp_path):
    from roadside.attacks.base import FitResult
    from roadside.bench.fit_data import FitDataError, FitRecord

    bad = FitRecord("k", [FitResult(np.full((30, 25), 1.5, dtype=np.float32), 0.0, 1)])
    bad.save(tmp_path / "fit")
    with pytest.raises(FitDataError, match=r"expected \[0, 1\]"):
        FitRecord.load(tmp_path / "fit").check((30, 25), 1)
    (tmp_path / "fit.json").write_text("<<<<<<< HEAD")
    with pytest.raises(FitDataError, match="does not parse"):
        FitRecord.load(tmp_path / "fit")


def test_a_native_batch_repeats_bit_for_bit_and_records_its_batch(tmp_path):
    from roadside.bench.isolation import IsolatedRunner

    cells = [Cell(s, VICTIM, "targeted", (("iterations", 3),), (0,), None, 3, 0, rungs=None)
             for s in ("left", "right")]
    runs = [IsolatedRunner(None, fit_threads=1).batched(cells) for _ in range(2)]
    for k in range(2):
        a, b = runs[0][k], runs[1][k]
        assert not isinstance(a, BaseException), a
        assert np.array_equal(np.asarray(a.textures[0]), np.asarray(b.textures[0]))
        assert a.fit_losses == b.fit_losses and a.per_seed == b.per_seed
        assert a.fit_numerics["batch"] == {"scenarios": ["left", "right"], "fits_per_cell": 1}


def test_a_fit_is_cached_apart_from_its_score_and_a_corrupt_one_refitted(tmp_path):
    from roadside.bench.isolation import IsolatedRunner

    cell = Cell("left", VICTIM, "random", (), (0,), 1, 1, 0, rungs=None)
    runner = IsolatedRunner(tmp_path, fit_threads=1)
    first = runner(cell)
    fit = tmp_path / "fits" / f"{cell.fit_key()}.json"
    assert fit.exists() and not (tmp_path / f"{cell.key()}.json").exists()  # the score is the grid's to cache
    assert runner(cell).per_seed == first.per_seed  # scored again from the cached fit
    fit.write_text("{ truncated")
    assert runner(cell).per_seed == first.per_seed  # refitted: random's draw is seeded
    assert fit.read_text().startswith("{\"kind\"")
