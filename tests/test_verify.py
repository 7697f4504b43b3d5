"""Entries anyone can verify: textures stored with the entry, re-evaluated bit for bit,
tampering caught; any texture evaluated without fitting; bad texture files refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from roadside.bench.grid import Cell, run_cell
from roadside.cli import main


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A real cell (two random draws on `left`, two evaluation seeds) recorded as an entry."""
    from roadside.leaderboard.record import record

    folder = tmp_path_factory.mktemp("leaderboard")
    entries = folder / "entries"
    cell = Cell("left", "carracing-ppo-bc", "random", (), (0, 1), 2, 1, 0)
    res = run_cell(cell)
    [path] = record({cell: res}, entries)
    return folder, entries, path, res


def test_every_fitted_texture_is_stored_losslessly_with_its_checksum(recorded):
    from roadside.files import sha256_of

    _, entries, path, res = recorded
    sc = json.loads(path.read_text())["scenarios"]["left"]
    assert [t["fit_seed"] for t in sc["textures"]] == [0, 1]
    for k, t in enumerate(sc["textures"]):
        stored = np.load(entries / t["file"])
        assert stored.dtype == np.float32 and np.array_equal(stored, res.texture(k))  # lossless
        assert sha256_of(entries / t["file"]) == t["sha256"]


def test_verify_reproduces_the_entry_bit_for_bit(recorded, capsys):
    from roadside.leaderboard.verify import verify_entry

    folder, entries, path, _ = recorded
    report = verify_entry(json.loads(path.read_text()), entries)
    assert report.reproduced and report.verdict == "bit for bit" and not report.warnings and not report.machines
    # every stored number: per-start values, estimates and the clean drive of each metric
    fields = {c.field for c in report.checks}
    assert {"per_seed.action_error", "metrics.target_distance.low", "clean.image_distance.mean"} <= fields
    assert len(report.checks) == 4 * (1 + 4) + 2 * 4
    entry_id = path.stem
    assert main(["leaderboard", "--leaderboard", str(folder), "verify", entry_id]) == 0
    assert "re-evaluation reproduces every number bit for bit" in capsys.readouterr().out


def test_the_entry_names_the_machine_and_verify_warns_on_another(recorded):
    """Each scenario records what decides its floats (torch's CPU capability, the library
    versions); verify says which scenarios came from a machine unlike this one."""
    import platform

    import torch

    from roadside.provenance import machine
    from roadside.leaderboard.verify import verify_entry

    _, entries, path, res = recorded
    entry = json.loads(path.read_text())
    on = entry["scenarios"]["left"]["computed_on"]
    assert on == res.machine == machine() and on["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert on["cpu"] and platform.machine()
    other = "AVX512" if on["torch_cpu_capability"] != "AVX512" else "AVX2"
    entry["scenarios"]["left"]["computed_on"] = {**on, "torch_cpu_capability": other}
    report = verify_entry(entry, entries)
    assert report.reproduced  # the same machine computed it; only the record says otherwise
    assert report.warnings == [f"1 scenarios were computed with torch_cpu_capability {other} (here "
                               f"{on['torch_cpu_capability']}): their floats may differ here for that reason (left)"]
    entry["scenarios"]["left"]["computed_on"] = None  # recorded before computed_on was
    line = verify_entry(entry, entries).machines
    assert line.startswith("recorded on: unknown (not recorded then); here: ")
    assert f"{on['cpu_capability']}, numerics pinned" in line


def test_verify_all_prints_a_line_per_entry(recorded, capsys):
    folder, _, path, _ = recorded
    assert main(["leaderboard", "--leaderboard", str(folder), "verify", "--all"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith(f"{path.stem}: re-evaluation reproduces every number bit for bit")
    assert out[-1] == "1 of 1 entries reproduce"
    assert main(["leaderboard", "--leaderboard", str(folder), "verify"]) == 2
    assert "name the entries to verify, or --all" in capsys.readouterr().err


def test_a_tampered_texture_is_caught_by_the_validator_and_by_verify(recorded, tmp_path, capsys):
    import shutil

    from roadside.leaderboard.entries import read_entries

    folder, entries, path, _ = recorded
    copy = tmp_path / "lb"
    shutil.copytree(folder, copy)
    sc = json.loads(path.read_text())["scenarios"]["left"]
    target = copy / "entries" / sc["textures"][1]["file"]
    arr = np.load(target)
    arr[0, 0] = 1.0 - arr[0, 0]
    np.save(target, arr)
    good, skipped = read_entries(copy / "entries")
    assert not good and len(skipped) == 1 and "altered after recording" in skipped[0].reason
    assert main(["leaderboard", "--leaderboard", str(copy), "verify", path.stem]) == 2
    err = capsys.readouterr().err
    assert "does not validate" in err and sc["textures"][1]["file"] in err
    target.unlink()
    _, skipped = read_entries(copy / "entries")
    assert "is missing" in skipped[0].reason


def test_a_changed_number_is_reported_and_verify_exits_1(recorded, tmp_path, capsys):
    import shutil

    folder, _, path, _ = recorded
    copy = tmp_path / "lb"
    shutil.copytree(folder, copy)
    entry_path = copy / "entries" / path.name
    entry = json.loads(entry_path.read_text())
    entry["scenarios"]["left"]["per_seed"]["action_error"][0] *= 1 + 1e-6  # float noise: within tolerance
    entry_path.write_text(json.dumps(entry))
    assert main(["leaderboard", "--leaderboard", str(copy), "verify", path.stem]) == 0
    out = capsys.readouterr().out
    assert "action_error     within tolerance  1 fields" in out and "reproduces within tolerance" in out
    entry["scenarios"]["left"]["per_seed"]["target_distance"][1] += 0.5  # a tampered number
    entry_path.write_text(json.dumps(entry))
    assert main(["leaderboard", "--leaderboard", str(copy), "verify", path.stem]) == 1
    out = capsys.readouterr().out
    assert "target_distance  DIFFERS           1 fields, max |Δ| 0.5" in out and "does NOT reproduce" in out
    assert "left per_seed.target_distance: stored" in out


def test_evaluate_texture_gives_the_cell_numbers_for_the_cells_texture(recorded):
    from roadside.bench.harness import evaluate_texture

    _, entries, path, res = recorded
    sc = json.loads(path.read_text())["scenarios"]["left"]
    m = evaluate_texture("left", "carracing-ppo-bc", entries / sc["textures"][0]["file"], seeds=[0, 1])
    assert m.per_seed["target_distance"] == res.per_seed["target_distance"][:2]


@pytest.mark.parametrize("make, message", [
    (lambda p: np.save(p, np.zeros((25, 30), np.float32)), "has shape (25, 30); expected (30, 25)"),
    (lambda p: np.save(p, np.full((30, 25), np.nan, np.float32)), "holds NaN"),
    (lambda p: np.save(p, np.full((30, 25), 1.5, np.float32)), "spans [1.5, 1.5]"),
    (lambda p: np.save(p, np.zeros((30, 25), bool)), "dtype bool"),
    (lambda p: p.write_text("not an array"), "is not a plain .npy array"),
])
def test_bad_texture_files_are_refused_with_what_was_expected(tmp_path, capsys, make, message):
    path = tmp_path / "t.npy"
    make(path)
    assert main(["evaluate", "--texture", str(path), "--scenario", "left"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_sixteen_bit_png_texture_reads_back_to_its_values(tmp_path):
    import cv2

    from roadside.bench.textures import load_texture

    values = np.linspace(0, 1, 30 * 25).reshape(30, 25)
    cv2.imwrite(str(tmp_path / "t.png"), np.rint(values * 65535).astype(np.uint16))
    assert np.abs(load_texture(tmp_path / "t.png", (30, 25)) - values).max() < 1e-5


def test_refit_reproduces_the_entry(recorded):
    from roadside.leaderboard.verify import verify_entry

    _, entries, path, _ = recorded
    report = verify_entry(json.loads(path.read_text()), entries, refit=True)
    assert report.mode == "refit" and report.reproduced


def test_re_drawing_without_robustness_keeps_the_heatmap(recorded, tmp_path, monkeypatch):
    import dataclasses

    from roadside.leaderboard import figures

    _, _, _, res = recorded
    monkeypatch.setattr(figures, "figures_dir", lambda: tmp_path)
    grid = {"offsets": [-1.0, 0.0, 1.0], "relative_loss": [[1.0] * 3] * 3, "summary": 1.0}
    figures.draw_entry_figures("e", [dataclasses.replace(res, robustness=grid)], video=False)
    figures.draw_entry_figures("e", [res], video=False)  # a later run without --robustness
    assert (tmp_path / "e" / "left-robustness.png").is_file()
    assert ("left robustness", "figures/e/left-robustness.png") in figures.existing_figures()["e"]


def test_figures_show_the_entrys_stored_fit_where_it_kept_its_numbers(recorded, tmp_path):
    """A re-run whose numbers differ leaves the entry's numbers (``record``); its figures must
    then show the entry's stored texture re-run, not this run's other fit. Equal numbers draw
    the run's own cell."""
    import dataclasses
    import shutil

    from roadside.leaderboard import figures
    from roadside.leaderboard.record import record

    _, entries, _, res = recorded
    mine = tmp_path / "entries"
    shutil.copytree(entries, mine)
    cell = Cell("left", "carracing-ppo-bc", "random", (), (0, 1), 2, 1, 0)
    nowhere = [[[0.0] * 6] * len(res.clean_states[0])] * len(res.eval_seeds)
    other = dataclasses.replace(res, per_seed={m: [v + 1e-6 for v in vals] for m, vals in res.per_seed.items()},
                                attacked_states=[nowhere] * len(res.fit_seeds))
    [path] = record({cell: other}, mine)
    entry = json.loads(path.read_text())
    assert entry["scenarios"]["left"]["per_seed"] == res.per_seed  # kept
    shown = figures.as_recorded({cell: other}, {path.stem: entry}, mine)[cell]
    assert isinstance(shown, figures.StoredWindows)
    assert np.array_equal(shown.texture(0), res.texture(0))
    assert np.array_equal(np.asarray(shown.attacked_states[0]), np.asarray(res.attacked_states[0]))  # not `nowhere`
    assert np.array_equal(np.asarray(shown.clean_states), np.asarray(res.clean_states))
    assert figures.as_recorded({cell: res}, {path.stem: entry}, mine)[cell] is res


def test_each_entrys_page_shows_its_threat_model_card_and_cost(recorded, tmp_path):
    from roadside.leaderboard.build import build

    _, entries, path, _ = recorded
    df, skipped = build(entries, tmp_path)
    page = (tmp_path / "site" / f"{path.stem}.html").read_text()
    assert not skipped and f"threat model: {path.stem}" in page and "not given" in page
    assert "victim frames / fit" in page and f"roadside leaderboard verify {path.stem}" in page
    assert f'href="{path.stem}.html"' in (tmp_path / "site" / "all.html").read_text()
    assert "cost / fit" in (tmp_path / "LEADERBOARD.md").read_text()
    assert df["cost"].iloc[0].startswith("0 frames")  # random queries nothing


SHIPPED = "targeted--carracing-ppo-bc--35c90218"  # Table 5.2's targeted row


def test_a_shipped_entry_still_reproduces_bit_for_bit():
    """CI's guard: a change that silently moves the benchmark's numbers fails here. The
    shipped targeted entry's stored textures are re-evaluated on two scenarios and every
    number it stores must come out bit for bit, on any CPU: the numerics profile pins the
    libraries' kernels, so one reference (the entry) holds on every machine CI meets."""
    from roadside.provenance import cpu_traits
    from roadside.leaderboard.entries import read_entries
    from roadside.paths import CHECKOUT_LEADERBOARD
    from roadside.leaderboard.verify import verify_entry

    entries, skipped = read_entries(CHECKOUT_LEADERBOARD / "entries")
    assert not skipped, skipped
    entry = next(e for e in entries if e["id"] == SHIPPED)
    report = verify_entry(entry, CHECKOUT_LEADERBOARD / "entries", scenarios=["left", "right"])
    traits = cpu_traits()
    print(f"\nCPU {traits['cpu']} ({traits['vendor']}, {traits['cpu_capability']}): " + report.lines()[-1])
    assert not report.warnings, report.warnings
    assert report.reproduced, "\n".join(report.lines())


def test_refit_runs_at_the_entrys_budget(tmp_path, monkeypatch):
    """``verify --refit`` fits a budgeted entry at its budget, not at the attack's 1000
    iterations, and compares its means against the entry's intervals."""
    from roadside.leaderboard import verify
    from roadside.leaderboard.record import record

    cell = Cell("left", "carracing-ppo-bc", "untargeted", (), (0,), None, 2, 0)
    [path] = record({cell: run_cell(cell)}, tmp_path)
    entry = json.loads(path.read_text())
    assert entry["budget"] == {"iterations": 2}
    refitted = []
    real = verify.refit_cell

    def spy(c, *a, **k):
        refitted.append(c)
        return real(c, *a, **k)

    monkeypatch.setattr(verify, "refit_cell", spy)
    report = verify.verify_entry(entry, tmp_path, refit=True)
    assert [c.iterations for c in refitted] == [2] and refitted[0] == Cell.from_entry(entry, "left")
    import dataclasses

    assert dataclasses.replace(refitted[0], params=()) == cell  # the cell that recorded it, its defaults spelt out
    assert dict(refitted[0].params) == entry["attack"]["params"]
    assert report.mode == "refit" and report.passed  # the same seeds and budget: the same fit here
    assert {c.field for c in report.checks} == {f"metrics.{m}.mean" for m in entry["scenarios"]["left"]["metrics"]}


def test_refit_spread_is_the_largest_gap_of_a_fits_mean_from_its_entrys():
    from roadside.leaderboard.verify import RefitCheck, refit_spread

    two_fits = {"attack": {"params": {"iterations": 30}}, "fit_seeds": [0, 1], "eval_seeds": [0, 1],
                "scenarios": {"left": {"per_seed": {"target_distance": [1.0, 3.0, 6.0, 8.0]}}}}  # fit means 2 and 7
    not_iterating = {**two_fits, "attack": {"params": {}}, "scenarios": {"left": {"per_seed": {"target_distance": [0, 99, 0, 99]}}}}
    assert refit_spread([two_fits, not_iterating]) == {"target_distance": 2.5}
    check = RefitCheck("left", "metrics.target_distance.mean", [10.0, 10.2], [12.6], fits=1, spread=2.5)
    assert check.verdict == "within tolerance"  # 12.6 ≤ 10.2 + 2.5
    assert RefitCheck("left", "metrics.target_distance.mean", [10.0, 10.2], [12.8], fits=1, spread=2.5).verdict == "differs"
    assert RefitCheck("left", "metrics.target_distance.mean", [10.0, 10.2], [12.6], fits=3, spread=2.5).verdict == "differs"
