"""Anytime fits (#29): a fit keeps its texture at the rungs of a ladder, each rung is the texture
of the same fit stopped there, bit for bit, with that fit's compute; the harness measures the
rungs like final textures; entries record them with their textures, ``verify`` re-evaluates
them; entries from before rungs still validate."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from roadside.attacks import RUNGS, get_attack
from roadside.attacks.base import FitJob
from roadside.bench.grid import Cell, run_cell
from roadside.envs.scenarios import get_scenario

VICTIM = "carracing-ppo-bc"
LADDER = (3, 7)


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import load_victim

    return load_victim(VICTIM)


@pytest.fixture(scope="module")
def world_model():
    from roadside.attacks.worldmodel import load_world_model

    return load_world_model("carracing")


def _counts(compute: dict) -> dict:
    """The counted units and iterations (seconds are the clock's)."""
    return {k: v for k, v in compute.items() if k != "seconds"}


def _fit(name, iterations, victim, world_model, seed=0, rungs=LADDER):
    return get_attack(name, iterations=iterations).run(get_scenario("left"), victim, world_model, seed=seed,
                                                       rungs=rungs)


_STOPPED: dict = {}


def _stopped(name, iterations, victim, world_model, seed=0):
    """A separate fit of ``iterations`` without rungs (each computed once for the module)."""
    key = (name, iterations, seed)
    if key not in _STOPPED:
        _STOPPED[key] = _fit(name, iterations, victim, world_model, seed=seed, rungs=None)
    return _STOPPED[key]


@pytest.mark.parametrize("name", ["targeted", "targeted-trajectory", "untargeted", "targeted-eot"])
def test_a_rung_is_the_fit_stopped_there(victim, world_model, name):
    """12 iterations with the ladder (3, 7): the rung at k is a fit of k iterations (same seed),
    bit for bit, and has spent what that fit spent; compute grows along the ladder."""
    long = _fit(name, 12, victim, world_model)
    assert [r.iterations for r in long.rungs] == list(LADDER)
    for rung in long.rungs:
        short = _stopped(name, rung.iterations, victim, world_model)
        assert short.rungs == ()  # no ladder, no rungs
        assert np.array_equal(rung.texture, short.texture) and rung.texture.dtype == np.float32
        assert _counts(rung.compute) == _counts(short.compute)
        assert rung.compute["iterations"] == rung.iterations
    steps = [_counts(r.compute) for r in long.rungs] + [_counts(long.compute)]
    for before, after in itertools.pairwise(steps):
        assert all(after[k] >= before[k] for k in before) and after["victim_frames"] > before["victim_frames"]
    seconds = [r.compute["seconds"] for r in long.rungs] + [long.compute["seconds"]]
    assert seconds == sorted(seconds) and all(s > 0 for s in seconds)


@pytest.mark.parametrize("name", ["targeted", "targeted-trajectory", "untargeted"])
def test_rungs_of_a_batch_are_those_of_each_fit_alone(victim, world_model, name):
    """Two fits side by side (``run_batch``): each fit's rungs are its separate fits' stopped there."""
    attack = get_attack(name, iterations=8)
    jobs = [FitJob(get_scenario("left"), 0), FitJob(get_scenario("left"), 1)]
    batch = attack.run_batch(jobs, victim, world_model, rungs=LADDER)
    for job, fitted in zip(jobs, batch):
        assert [r.iterations for r in fitted.rungs] == list(LADDER)
        for rung in fitted.rungs:
            alone = _stopped(name, rung.iterations, victim, world_model, seed=job.seed)
            assert np.array_equal(rung.texture, alone.texture)
            assert _counts(rung.compute) == _counts(alone.compute)


def test_the_rung_at_the_total_is_the_final_texture_and_random_has_none(victim, world_model):
    fitted = _fit("untargeted", 7, victim, world_model, rungs=(3, 7, 30))  # 30: past the fit, never reached
    assert [r.iterations for r in fitted.rungs] == [3, 7]
    assert np.array_equal(fitted.rungs[-1].texture, fitted.texture)
    assert _counts(fitted.rungs[-1].compute) == _counts(fitted.compute)
    assert get_attack("random").run(get_scenario("left"), victim, seed=0).rungs == ()  # a draw, no iterations
    with pytest.raises(ValueError, match="rung 0 is not accepted"):
        _fit("untargeted", 7, victim, world_model, rungs=(0, 3))


def test_world_model_backward_frames_are_counted(victim, world_model):
    """The frames the loss backpropagates through the world model: the predictions, not the encoding."""
    fitted = _fit("targeted", 2, victim, world_model, rungs=None)
    assert fitted.compute["world_model_backward_frames"] == 2 * 25
    assert fitted.compute["world_model_frames"] == 2 * (25 + 25)
    assert _fit("untargeted", 2, victim, world_model, rungs=None).compute["world_model_backward_frames"] == 0


# --------------------------------------------------------------------------- cells and their keys


def test_a_cell_keeps_the_rungs_its_fits_reach_and_its_old_key_without_them():
    plain = Cell("left", VICTIM, "targeted", iterations=30, rungs=None)
    assert plain.rungs == () and "rungs" not in plain.config()  # the key it had before rungs
    assert Cell("left", VICTIM, "targeted", iterations=30).rungs == (10, 30)  # RUNGS within the budget
    assert Cell("left", VICTIM, "targeted").rungs == RUNGS
    assert Cell("left", VICTIM, "targeted", (("iterations", 100),)).rungs == (10, 30, 100)
    assert Cell("left", VICTIM, "random").rungs == ()  # does not iterate
    assert Cell("left", VICTIM, "random").key() == Cell("left", VICTIM, "random", rungs=None).key()
    # a ladder that changes what the fits keep changes the key; one that differs past the budget does not
    assert Cell("left", VICTIM, "targeted", iterations=30, rungs=(10,)).key() != \
        Cell("left", VICTIM, "targeted", iterations=30).key() != plain.key()
    assert Cell("left", VICTIM, "targeted", iterations=30, rungs=(10, 30, 500)).key() == \
        Cell("left", VICTIM, "targeted", iterations=30).key()


def test_bench_rungs_option():
    from roadside.cli.bench import parse_rungs

    assert parse_rungs(["none"]) == () and parse_rungs(["10", "30", "100"]) == (10, 30, 100)
    with pytest.raises(ValueError, match="--rungs ten is not accepted"):
        parse_rungs(["ten"])
    from roadside.bench.selection import Selection, select_cells

    [cell] = select_cells(Selection(scenarios=["left"], attacks=["targeted"], victims=[VICTIM], iterations=100,
                                    rungs=(10, 30, 100)))
    assert cell.rungs == (10, 30, 100)
    [off] = select_cells(Selection(scenarios=["left"], attacks=["targeted"], victims=[VICTIM], iterations=100,
                                   rungs=()))
    assert off.rungs == () and off.key() != cell.key()
    with pytest.raises(ValueError, match="--rungs"):
        select_cells(Selection(scenarios=["left"], attacks=["targeted"], victims=[VICTIM], rungs=(-1,)))


# --------------------------------------------------------------------------- the harness, entries, verify


@pytest.fixture(scope="module")
def cell_result():
    """Two fits of 4 iterations, rungs at 2 and 4, two evaluation starts."""
    cell = Cell("left", VICTIM, "untargeted", (), (0, 1), 2, 4, rungs=(2, 4))
    return cell, run_cell(cell)


def test_the_harness_measures_every_rung(cell_result, victim):
    from roadside.bench.harness import measure

    cell, res = cell_result
    assert [r["iterations"] for r in res.rungs] == [2, 4]
    at2, at4 = res.rungs
    # the rung at the total is the final textures and numbers
    assert at4["textures"] == res.textures and at4["per_seed"] == res.per_seed and at4["metrics"] == res.metrics
    assert [c["iterations"] for c in at2["compute"]] == [2, 2]
    assert all(_counts(c) == _counts(f) for c, f in zip(at4["compute"], res.fit_compute))
    # a rung's numbers are its textures measured like any texture, fit-major
    textures = [np.asarray(t, dtype=np.float32) for t in at2["textures"]]
    assert not np.array_equal(textures[0], res.texture(0))
    m = measure(get_scenario("left"), victim, textures, [0, 1], 25)
    assert at2["per_seed"] == m.per_seed and len(at2["per_seed"]["action_error"]) == 2 * 2
    # the cache's JSON form keeps them
    from roadside.bench.results import CellResult

    back = CellResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert back.rungs == json.loads(json.dumps(res.rungs)) and back.cell == cell


def test_entries_record_rungs_and_verify_reproduces_them(cell_result, tmp_path):
    from roadside.files import sha256_of
    from roadside.leaderboard.entries import EntryError, read_entries, validate
    from roadside.leaderboard.record import record
    from roadside.leaderboard.verify import verify_entry

    cell, res = cell_result
    [path] = record({cell: res}, tmp_path)
    [entry], skipped = read_entries(tmp_path)
    assert not skipped
    rungs = entry["scenarios"]["left"]["rungs"]
    assert [r["iterations"] for r in rungs] == [2, 4]
    assert rungs[0]["compute"]["iterations"] == 2.0 and rungs[0]["compute"] == res.rung_compute_per_fit(res.rungs[0])
    assert rungs[0]["per_seed"] == res.rungs[0]["per_seed"]
    for rung, computed in zip(rungs, res.rungs):
        assert [t["fit_seed"] for t in rung["textures"]] == [0, 1]
        for t, data in zip(rung["textures"], computed["textures"]):
            assert f"-rung{rung['iterations']}-" in t["file"] and sha256_of(tmp_path / t["file"]) == t["sha256"]
            assert np.array_equal(np.load(tmp_path / t["file"]), np.asarray(data, dtype=np.float32))
    report = verify_entry(entry, tmp_path)
    fields = {c.field for c in report.checks}
    assert "rungs.2.per_seed.action_error" in fields and "rungs.4.metrics.target_distance.mean" in fields
    assert report.reproduced, report.lines()
    # a re-record without rungs keeps those it did not recompute
    record({cell: dataclasses.replace(res, rungs=[])}, tmp_path)
    again = json.loads(path.read_text())["scenarios"]["left"]
    assert again["rungs"] == rungs and all((tmp_path / t["file"]).is_file() for r in rungs for t in r["textures"])
    # a rung texture altered after recording is caught
    (tmp_path / rungs[0]["textures"][0]["file"]).write_bytes(b"not a texture")
    with pytest.raises(EntryError, match=r"rungs\[0\]\.textures\[0\].*sha256"):
        validate(entry, tmp_path)


def test_a_stored_rung_perturbed_differs_in_verify(cell_result, tmp_path):
    from roadside.leaderboard.record import record
    from roadside.leaderboard.verify import verify_entry

    cell, res = cell_result
    [path] = record({cell: res}, tmp_path)
    entry = json.loads(path.read_text())
    entry["scenarios"]["left"]["rungs"][0]["per_seed"]["action_error"][0] += 1.0
    report = verify_entry(entry, tmp_path)
    assert not report.reproduced
    assert {c.field for c in report.checks if not c.same} == {"rungs.2.per_seed.action_error"}


def test_entries_without_rungs_validate_and_bad_rungs_do_not(cell_result, tmp_path):
    from roadside.leaderboard.entries import Entry, EntryError, read_entries, validate
    from roadside.leaderboard.record import record
    from roadside.paths import CHECKOUT_LEADERBOARD

    shipped, skipped = read_entries(CHECKOUT_LEADERBOARD / "entries")
    old = [e for e in shipped if not any("rungs" in sc for sc in e["scenarios"].values())]
    assert old and not skipped  # the shipped entries predate rungs, and are valid
    assert Entry.from_dict(old[0]).to_dict() == old[0]
    cell, res = cell_result
    [path] = record({cell: res}, tmp_path)
    entry = json.loads(path.read_text())
    without = json.loads(json.dumps(entry))
    del without["scenarios"]["left"]["rungs"]
    validate(without, tmp_path)

    def broken(change):
        e = json.loads(json.dumps(entry))
        change(e["scenarios"]["left"]["rungs"])
        return e

    for change, message in [
        (lambda r: r.reverse(), "must be an integer above the rung before"),
        (lambda r: r[0]["compute"].update(seconds=math.inf), "compute.seconds must be a finite number"),
        (lambda r: r[0]["metrics"].pop("action_error"), r"metrics lacks \['action_error'\]"),
        (lambda r: r[0]["per_seed"]["action_error"].pop(), "lists 3 values; the scenario's own lists 4"),
        (lambda r: r[1]["textures"].pop(), "lists 1 textures for 2 fits"),
        (lambda r: r[0].update(iterations="2"), "must be an integer"),
    ]:
        with pytest.raises(EntryError, match=message):
            validate(broken(change))
