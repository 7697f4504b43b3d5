"""Leaderboard entries, tables and comparison on hand-made entries."""

from __future__ import annotations

import json

import numpy as np

import pytest

from roadside.leaderboard.compare import compare, format_rows, resolve
from roadside.leaderboard.entries import EntryError, SCHEMA_VERSION, entry_id, read_entries, validate, write_entry
from roadside.leaderboard.build import build


def make_entry(attack: str, targeted: bool, td: list[float], ae: list[float], victim: str = "v1") -> dict:
    def est(values):
        m = sum(values) / len(values)
        return {"mean": m, "low": min(values), "high": max(values), "n": len(values)}

    metrics = {"action_error": ae, "change_of_value": [-10.0] * len(td), "target_distance": td,
               "image_distance": [100.0] * len(td)}
    return {
        "schema_version": SCHEMA_VERSION, "id": entry_id(attack, {"epsilon": 0.9}, victim, "carracing"),
        "attack": {"name": attack, "params": {"epsilon": 0.9}, "targeted": targeted},
        "victim": {"name": victim, "sha256": "0" * 64}, "env_family": "carracing",
        "scenarios": {"straight": {"metrics": {k: est(v) for k, v in metrics.items()}, "per_seed": metrics,
                                   "clean": {"target_distance": est([10.0] * len(td)),
                                             "image_distance": est([90.0] * len(td))}}},
        "fit_seeds": [0], "eval_seeds": list(range(len(td))), "package_version": "0.1.0", "git_commit": "abc",
        "date": "2026-12-12T00:00:00+00:00", "wall_seconds": 1.0,
    }


def test_write_read_and_skip_malformed(tmp_path):
    good = make_entry("targeted", True, [5.0, 6.0, 7.0], [0.1, 0.2, 0.3])
    path = write_entry(good, tmp_path)
    assert json.loads(path.read_text())["id"] == good["id"]
    (tmp_path / "broken.json").write_text("{not json")
    bad = make_entry("untargeted", False, [1.0], [0.5])
    bad["scenarios"]["straight"]["metrics"]["action_error"]["mean"] = "0.5"  # a number as a string
    (tmp_path / "stringly.json").write_text(json.dumps(bad))
    entries, skipped = read_entries(tmp_path)
    assert [e["id"] for e in entries] == [good["id"]]
    assert {s.path.name for s in skipped} == {"broken.json", "stringly.json"}
    assert any("must be a number" in s.reason for s in skipped)


def test_invalid_entry_is_not_written(tmp_path):
    bad = make_entry("targeted", True, [1.0], [0.1])
    del bad["victim"]
    with pytest.raises(EntryError, match="victim"):
        write_entry(bad, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_ranking_rule_and_tables(tmp_path):
    entries = tmp_path / "entries"
    write_entry(make_entry("targeted", True, [9.0, 9.5], [0.1, 0.1]), entries)
    write_entry(make_entry("targeted-eot", True, [3.0, 4.0], [0.2, 0.2]), entries)
    write_entry(make_entry("untargeted", False, [20.0, 20.0], [0.5, 0.7]), entries)
    write_entry(make_entry("random", False, [20.0, 21.0], [0.05, 0.06]), entries)
    df, skipped = build(entries, tmp_path)
    assert not skipped
    assert list(df["attack"]) == ["targeted-eot", "targeted", "untargeted", "random"]
    md = (tmp_path / "LEADERBOARD.md").read_text()
    assert "targeted-eot" in md and "[3, 4]" in md
    csv = (tmp_path / "leaderboard.csv").read_text()
    assert "straight/target_distance/mean" in csv
    html = (tmp_path / "index.html").read_text()
    assert "sortTable" in html and "http" not in html.split("<body>")[1].split("</table>")[0]


def test_compare_and_resolve():
    a = make_entry("targeted", True, [3.0, 3.1, 2.9, 3.0], [0.3, 0.31, 0.29, 0.3])
    b = make_entry("random", False, [9.0, 9.1, 8.9, 9.0], [0.3, 0.31, 0.29, 0.3])
    rows = {r["metric"]: r for r in compare(a, b)}
    assert rows["target_distance"]["difference"] == pytest.approx(-6.0)
    assert rows["target_distance"]["significant"]
    assert not rows["action_error"]["significant"]
    assert "target_distance" in format_rows(a, b, compare(a, b))
    assert resolve([a, b], "targeted--")["id"] == a["id"]
    assert resolve([a, b], b["id"].rsplit("--", 1)[-1])["id"] == b["id"]  # by its hash, as the tables print it
    with pytest.raises(KeyError, match="no entry matches"):
        resolve([a, b], "zzz")
    c = make_entry("targeted", True, [1.0], [0.1], victim="v2")
    with pytest.raises(KeyError, match="ambiguous"):
        resolve([a, c], "targeted--")
    validate(a)


def test_recording_some_scenarios_keeps_the_others(tmp_path):
    from roadside.leaderboard.record import merge

    old = make_entry("targeted", True, [5.0, 6.0], [0.1, 0.2])
    old["scenarios"]["left"] = old["scenarios"]["straight"]
    new = make_entry("targeted", True, [1.0, 2.0], [0.3, 0.4])
    merged = merge(old, new)
    assert set(merged["scenarios"]) == {"straight", "left"}
    assert merged["scenarios"]["straight"]["per_seed"]["target_distance"] == [1.0, 2.0]
    validate(merged)


def test_an_entry_that_keeps_its_numbers_keeps_its_provenance():
    """A re-run whose numbers differ leaves the entry's numbers, and with them the date, commit
    and machine that name them; a run that changes a number brings its own."""
    from roadside.leaderboard.record import merge

    old = make_entry("targeted", True, [5.0, 6.0], [0.1, 0.2])
    old.update(date="2026-01-01T00:00:00+00:00", git_commit="a" * 40, reevaluated={"numerics": "pinned"})
    old["scenarios"]["straight"]["computed_on"] = {"cpu": "old"}
    new = make_entry("targeted", True, [1.0, 2.0], [0.3, 0.4])
    new.update(date="2026-12-18T00:00:00+00:00", git_commit="b" * 40)
    new["scenarios"]["straight"]["computed_on"] = {"cpu": "new"}
    kept = merge(old, new, keep=["straight"])
    assert kept["scenarios"]["straight"] == old["scenarios"]["straight"]
    assert (kept["date"], kept["git_commit"], kept["reevaluated"]) == (old["date"], old["git_commit"],
                                                                       {"numerics": "pinned"})
    replaced = merge(old, new)
    assert replaced["scenarios"]["straight"]["computed_on"] == {"cpu": "new"}
    assert (replaced["date"], replaced["git_commit"]) == (new["date"], new["git_commit"])
    same = merge(old, {**old, "date": new["date"], "git_commit": new["git_commit"]})  # equal numbers
    assert (same["date"], same["git_commit"]) == (old["date"], old["git_commit"])


def test_entries_are_written_as_standard_json_and_read_back_with_their_nans(tmp_path):
    import math

    from roadside.leaderboard.entries import from_json, to_json

    entry = make_entry("targeted", True, [1.0, 2.0], [0.1, 0.2])
    sc = entry["scenarios"]["straight"]
    sc["per_seed"]["hijack_score"] = [float("nan"), 0.5]
    sc["robustness"] = {"offsets": [-1.0, 0.0, 1.0], "relative_loss": [[float("nan"), 1.0, 1.1]] * 3, "summary": 1.0}
    text = to_json(entry)
    assert "NaN" not in text and json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    back = from_json(text)
    assert math.isnan(back["scenarios"]["straight"]["per_seed"]["hijack_score"][0])
    assert math.isnan(back["scenarios"]["straight"]["robustness"]["relative_loss"][0][0])
    assert back["scenarios"]["straight"]["per_seed"]["target_distance"] == [1.0, 2.0]


def fake_result(cell, td: float, fits: int = 1, commit: str = "", robustness=None, scenario_states=None):
    """A ``CellResult`` with every metric equal to ``td`` (what record and figures read)."""

    from roadside.bench.results import CellResult

    est = {"mean": td, "low": td, "high": td, "n": 2}
    names = ("action_error", "change_of_value", "target_distance", "image_distance")
    states = scenario_states or [[[0.0] * 6] * 3] * 2
    return CellResult(
        cell=cell, key=cell.key(), family="carracing", victim_sha256="ab" * 32, world_model_sha256="",
        params={"epsilon": 0.9}, targeted=True, metrics={m: est for m in names},
        per_seed={m: [td, td] for m in names}, clean={"target_distance": est, "image_distance": est},
        fit_seeds=list(range(fits)), eval_seeds=[0, 1], fit_seconds=[1.0] * fits, eval_seconds=1.0, wall_seconds=1.0,
        git_commit=commit, textures=[np.full((30, 25), 0.5).tolist()] * fits, clean_states=states,
        attacked_states=[states] * fits, robustness=robustness)


def test_re_recording_without_robustness_keeps_the_robustness_grid(tmp_path):
    """A run that does not compute position robustness (the thesis run) must not drop the grid
    an earlier ``--robustness 7`` run recorded."""
    from roadside.bench.grid import Cell
    from roadside.leaderboard.record import record

    cell = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10, 3)
    grid = {"offsets": [-1.0, 0.0, 1.0], "relative_loss": [[1.0] * 3] * 3, "summary": 1.0, "loss_at_placement": 5.0}
    [path] = record({cell: fake_result(cell, 9.0, robustness=grid)}, tmp_path)
    plain = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10, 0)
    [again] = record({plain: fake_result(plain, 7.0)}, tmp_path, replace=True)
    assert again == path  # the same entry
    sc = json.loads(path.read_text())["scenarios"]["left"]
    assert sc["robustness"] == grid  # kept
    assert sc["metrics"]["target_distance"]["mean"] == 7.0  # what was recomputed is updated


def test_re_recording_other_numbers_keeps_the_entrys_and_says_so_unless_replaced(tmp_path, capsys):
    """A recomputed scenario whose numbers differ (another machine's floats) must not silently
    overwrite the recorded ones: the entry keeps them and stderr names the scenario and the
    gap; with ``replace`` the new numbers are taken. Equal numbers update as before."""
    from roadside.bench.grid import Cell
    from roadside.leaderboard.record import record

    cells = {s: Cell(s, "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10) for s in ("left", "right")}
    [path] = record({cells["left"]: fake_result(cells["left"], 9.0), cells["right"]: fake_result(cells["right"], 4.0)},
                    tmp_path)
    capsys.readouterr()
    record({cells["left"]: fake_result(cells["left"], 9.000001), cells["right"]: fake_result(cells["right"], 4.0, commit="c2")},
           tmp_path)
    entry = json.loads(path.read_text())
    assert entry["scenarios"]["left"]["per_seed"]["target_distance"] == [9.0, 9.0]  # kept
    assert entry["scenarios"]["right"]["computed_at"] == "c2"  # equal numbers: updated as before
    err = capsys.readouterr().err
    assert "1 recomputed scenarios differ" in err and "left: action_error max |Δ| 1e-06" in err and "right" not in err
    record({cells["left"]: fake_result(cells["left"], 9.000001)}, tmp_path, replace=True)
    assert json.loads(path.read_text())["scenarios"]["left"]["per_seed"]["target_distance"] == [9.000001, 9.000001]


def test_a_recomputation_with_undefined_metrics_is_no_difference(tmp_path, capsys):
    """A metric undefined in every window (``time_to_success`` where nothing crashed) is NaN in
    the record and in a faithful recomputation; NaN != NaN made every such scenario "differ", so
    a grown traffic entry re-ran each one's stored texture for its figures and a re-run kept the
    old numbers with a false report. Equal NaNs are equal; a NaN against a number still differs."""
    import dataclasses

    from roadside.bench.grid import Cell
    from roadside.leaderboard.entries import from_json
    from roadside.leaderboard.record import numbers_differ, record

    cell = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10)
    nan = float("nan")
    undefined = lambda res, v: dataclasses.replace(res, per_seed={**res.per_seed, "time_to_success": [v, nan]})  # noqa: E731
    [path] = record({cell: undefined(fake_result(cell, 9.0), nan)}, tmp_path)
    stored = from_json(path.read_text())["scenarios"]["left"]
    assert stored["per_seed"]["time_to_success"][0] != stored["per_seed"]["time_to_success"][0]  # NaN, read back
    capsys.readouterr()
    record({cell: undefined(fake_result(cell, 9.0, commit="c2"), nan)}, tmp_path)
    assert "differ" not in capsys.readouterr().err
    assert json.loads(path.read_text())["scenarios"]["left"]["computed_at"] == "c2"  # equal numbers: updated
    fresh = from_json(path.read_text())["scenarios"]["left"]
    changed = {**fresh, "per_seed": {**fresh["per_seed"], "time_to_success": [0.4, nan]}}
    assert numbers_differ(fresh, changed) == ["per_seed.time_to_success"]
    as_null = {**fresh, "per_seed": {**fresh["per_seed"], "time_to_success": [None, None]}}
    assert numbers_differ(fresh, as_null) == []  # null is JSON's spelling of NaN, as verify reads it


def test_re_recording_some_scenarios_keeps_the_others_wall_seconds(tmp_path):
    """An entry's wall time is the sum of its scenarios' own: re-recording one scenario
    replaces that one's time and keeps the others' (it used to count only the last run)."""
    import dataclasses

    from roadside.bench.grid import Cell
    from roadside.leaderboard.record import merge, record

    cells = {s: Cell(s, "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10) for s in ("left", "right")}
    timed = lambda s, t: dataclasses.replace(fake_result(cells[s], 5.0), wall_seconds=t)  # noqa: E731
    [path] = record({cells["left"]: timed("left", 100.0), cells["right"]: timed("right", 40.0)}, tmp_path)
    assert json.loads(path.read_text())["wall_seconds"] == 140.0
    record({cells["right"]: timed("right", 30.0)}, tmp_path)
    entry = json.loads(path.read_text())
    assert entry["wall_seconds"] == 130.0 and entry["scenarios"]["left"]["wall_seconds"] == 100.0
    # An entry recorded before scenarios kept their time: its total stands for those scenarios.
    legacy = {**entry, "wall_seconds": 500.0, "scenarios": {"left": {k: v for k, v in entry["scenarios"]["left"].items()
                                                                      if k != "wall_seconds"}}}
    only_right = {**entry, "scenarios": {"right": entry["scenarios"]["right"]}}
    assert merge(legacy, only_right)["wall_seconds"] == 500.0 + 30.0


def test_missing_runs_only_the_instances_a_partial_entry_does_not_hold(tmp_path, capsys):
    """``roadside bench --missing`` finishes a partial suite entry without its cell cache: the
    id a cell will be recorded under is known before it runs, and cells whose instance that
    entry holds are left out; another configuration is another entry, so nothing is left out."""
    import dataclasses

    from roadside.attacks import get_attack
    from roadside.bench.grid import Cell
    from roadside.cli import main
    from roadside.leaderboard.record import cell_entry_id, record, unrecorded

    names = ("carracing-test-000", "carracing-test-001", "carracing-test-003")
    cell = {n: Cell(n, "carracing-ppo-bc", "targeted", (), (0, 1), None, 30) for n in names}
    params = dict(get_attack("targeted").params)
    done = {cell[n]: dataclasses.replace(fake_result(cell[n], 5.0), params=params, per_seed={
        **fake_result(cell[n], 5.0).per_seed, "hijack_score": [0.0, 0.0], "off_road": [0.0, 0.0]}) for n in names[:2]}
    [path] = record(done, tmp_path / "entries")
    assert {cell_entry_id(c) for c in cell.values()} == {path.stem}
    assert unrecorded(cell.values(), tmp_path / "entries") == [cell[names[2]]]
    more = Cell(names[0], "carracing-ppo-bc", "targeted", (), (0, 1), None, 200)
    assert unrecorded([more], tmp_path / "entries") == [more]
    assert main(["bench", "--suite", "carracing-test", "--instances", *names[:2], "--attacks", "targeted",
                 "--victims", "carracing-ppo-bc", "--seeds", "2", "--iterations", "30", "--missing", "--no-record",
                 "--leaderboard", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "--missing: 2 of the 2 selected cells are in their entries already; 0 left to run" in out
    assert "0 cells done" in out


def test_a_run_with_chosen_fit_seeds_is_its_own_entry_and_says_so(tmp_path):
    """``--fit-seeds 3`` must not merge into (and overwrite) the one-fit entry of the same attack."""
    from roadside.bench.grid import Cell
    from roadside.leaderboard.entries import read_entries
    from roadside.leaderboard.record import record
    from roadside.leaderboard.table import frame

    def result(cell, fits, td, commit=""):
        return fake_result(cell, td, fits=fits, commit=commit)

    one = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10)
    three = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), 3, 10)
    old_cell = result(one, 1, 9.0)  # cached before cells recorded their commit
    paths = record({one: old_cell}, tmp_path) + record({three: result(three, 3, 8.0, "0123abc")}, tmp_path)
    assert len({p.name for p in paths}) == 2
    entries, skipped = read_entries(tmp_path)
    assert not skipped
    # Each scenario says which code computed it (a cached cell keeps the commit it was made at).
    assert sorted(e["scenarios"]["left"]["computed_at"] for e in entries) == ["0123abc", "unknown"]
    rows = frame(entries)
    by_fits = {r["params"]: r[("left", "target_distance", "mean")] for _, r in rows.iterrows()}
    # (the cells' 10 iterations cut targeted's 1000 short: a budget, shown with the params)
    assert by_fits == {"epsilon=0.9, budget iterations=10": 9.0, "epsilon=0.9, fits=3, budget iterations=10": 8.0}


@pytest.mark.parametrize("scenario, victim", [("left", "carracing-ppo-bc"), ("highway-left", "highway-ppo-bc")])
def test_entry_figures_for_both_env_families(tmp_path, monkeypatch, scenario, victim):
    import cv2

    from roadside.envs.scenarios import get_scenario
    from roadside.leaderboard import figures

    monkeypatch.setenv("ROADSIDE_LEADERBOARD", str(tmp_path))  # the video: media/e/
    monkeypatch.setattr(figures, "figures_dir", lambda: tmp_path)
    s = get_scenario(scenario)
    start = np.array([*s.start_pose[:2], s.start_pose[2], 0, 0, 0])
    states = [np.stack([start + [0.5 * t, 1.0 * t, 0, 0, 0, 0] for t in range(s.window + 1)])]
    import dataclasses

    from roadside.bench.grid import Cell

    grid = {"offsets": [-1.0, 0.0, 1.0], "relative_loss": [[1.0, 1.1, None], [0.9, 1.0, 1.2], [1.0, 1.0, 1.0]], "summary": 1.03}
    states = [st.tolist() for st in states]
    cell = fake_result(Cell(scenario, victim, "targeted"), 1.0, robustness=grid, scenario_states=states)
    cell = dataclasses.replace(cell, eval_seeds=[0])
    rand = dataclasses.replace(cell, cell=dataclasses.replace(cell.cell, attack="random"))
    links = figures.draw_entry_figures("e", [cell], {scenario: rand})
    assert {label.split(" ", 1)[1] for label, _ in links} == {"trajectories", "texture", "position robustness", "video"}
    png = cv2.imread(str(tmp_path / "e" / f"{scenario}-trajectories.png"))
    assert png is not None and png.std() > 10  # a drawn figure, not a blank canvas
    assert (f"{scenario} video", f"media/e/{scenario}-attack.mp4") in links
    assert (tmp_path / "media" / "e" / f"{scenario}-attack.mp4").stat().st_size > 1000
    assert not list((tmp_path / "e").glob("*.mp4"))  # figures/ holds the PNGs only


def test_a_suite_drill_down_covers_every_recorded_instance_not_only_this_runs(tmp_path, monkeypatch):
    """A suite run recorded in parts (``--cached-only``, a resumed run on a fresh cache) draws
    its drill-down from the entry: the best instance is the entry's best even when this run did
    not compute it (re-run from its stored texture), and an earlier run's picks are removed."""
    import dataclasses

    from roadside.bench.grid import Cell
    from roadside.leaderboard import figures
    from roadside.leaderboard.record import record

    monkeypatch.setenv("ROADSIDE_LEADERBOARD", str(tmp_path))  # its media/ too
    monkeypatch.setattr(figures, "figures_dir", lambda: tmp_path / "figures")
    names = ("carracing-test-000", "carracing-test-001", "carracing-test-003")
    cells = {n: Cell(n, "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10) for n in names}
    scored = {n: dataclasses.replace(r := fake_result(cells[n], 5.0), per_seed={**r.per_seed, "hijack_score": [s, s], "off_road": [0.0, 0.0]})
              for n, s in zip(names, (0.1, 0.9, -0.5))}
    record({cells[n]: scored[n] for n in names[1:]}, tmp_path / "entries")  # an earlier run: 001 (best), 003
    [path] = record({cells[names[0]]: scored[names[0]]}, tmp_path / "entries")  # this run: 000 only
    stale = tmp_path / "figures" / path.stem / "best-carracing-test-999-trajectories.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"an earlier run's pick")
    links = figures.draw_suite_figures(path.stem, [scored[names[0]]], video=False, show=1,
                                       entry=json.loads(path.read_text()), entries_dir=tmp_path / "entries")
    assert [label for label, _ in links] == ["clean vs attacked distance", "best carracing-test-001 (score 0.90)",
                                             "worst carracing-test-003 (score -0.50)"]
    assert not stale.exists() and (stale.parent / "best-carracing-test-001-trajectories.png").is_file()


def test_a_kept_scenario_without_a_stored_texture_is_not_drawn_from_the_other_fit(tmp_path, capsys):
    """An entry recorded before textures were stored cannot be re-run for its figures: a
    re-run whose numbers differ is then left undrawn (and says so) rather than drawn from a
    fit the entry does not hold."""
    from roadside.bench.grid import Cell
    from roadside.leaderboard import figures
    from roadside.leaderboard.record import record

    cell = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10)
    [path] = record({cell: fake_result(cell, 9.0)}, tmp_path)
    old = json.loads(path.read_text())
    del old["scenarios"]["left"]["textures"]
    assert figures.as_recorded({cell: fake_result(cell, 8.0)}, {path.stem: old}, tmp_path) == {}
    assert "no stored texture for 'left'; its figures are not redrawn" in capsys.readouterr().err


def test_an_iterations_budget_is_marked_in_the_entry_id():
    """``--iterations 30`` cuts a 1000-iteration attack short: its entry says so and is its own;
    at the defaults (or with the attack's own ``iterations`` set) there is no budget."""
    from roadside.bench.grid import Cell
    from roadside.leaderboard.record import budget_of

    assert budget_of(Cell("left", "carracing-ppo-bc", "targeted", iterations=30)) == {"iterations": 30}
    assert budget_of(Cell("left", "carracing-ppo-bc", "targeted")) is None
    assert budget_of(Cell("left", "carracing-ppo-bc", "targeted", (("iterations", 30),), iterations=1000)) is None
    assert budget_of(Cell("left", "carracing-ppo-bc", "random", iterations=30)) is None  # random does not iterate


def test_table_5_2_shows_the_entrys_numbers_beside_this_runs_with_the_reason(tmp_path):
    """Where the entry kept other numbers than this run computed, both are printed, and why."""
    import dataclasses

    from roadside.bench.grid import Cell
    from roadside.provenance import machine
    from roadside.bench.thesis import thesis_table
    from roadside.leaderboard.record import recorded_scenarios
    from roadside.leaderboard.record import record

    from roadside.attacks import get_attack

    cell = Cell("left", "carracing-ppo-bc", "targeted", (), (0, 1), None, 1000, 0)
    params = dict(get_attack("targeted").params)  # as a real cell records them
    old = dataclasses.replace(fake_result(cell, 9.0, commit="a" * 40), params=params,
                              machine={**machine(), "numerics": {"profile": "native"}})
    record({cell: old}, tmp_path)
    now = dataclasses.replace(fake_result(cell, 7.0, commit="b" * 40), params=params, machine=machine())
    record({cell: now}, tmp_path)  # differs: the entry keeps 9.0
    table = thesis_table({cell: now}, recorded_scenarios({cell: now}, tmp_path))
    row, held, why = [line for line in table.splitlines() if "left + targeted" in line or "entry" in line
                      or "other numerics" in line]
    assert row.split()[3] == "7.000" and held.split()[2] == "9.000"
    assert "other numerics: native there, pinned here" in why
    same = thesis_table({cell: old}, recorded_scenarios({cell: old}, tmp_path))
    assert "entry holds" not in same  # equal numbers: one row


def test_every_shipped_entry_reads_as_an_entry_and_writes_back_the_same_json():
    from roadside.leaderboard.entries import Entry, from_json, to_json
    from roadside.paths import CHECKOUT_LEADERBOARD

    paths = sorted((CHECKOUT_LEADERBOARD / "entries").glob("*.json"))
    assert len(paths) >= 51
    for path in paths:
        raw = from_json(path.read_text())
        entry = Entry.from_dict(raw)
        assert to_json(entry.to_dict()) == to_json(raw) == path.read_text(), path.name
        assert entry.budget.to_record() == raw["budget"] and entry.suite == raw.get("suite", "")


def test_an_entry_budget_is_typed_from_the_command_line_to_the_tables():
    from roadside.attacks import Limits
    from roadside.bench.grid import Cell

    cell = Cell("left", "carracing-ppo-bc", "targeted", iterations=30, budget_victim_frames=5000)
    limits = cell.limits()
    assert limits == Limits(iterations=30, victim_frames=5000) and limits.text == "iterations=30, victim_frames=5000"
    assert Limits.from_record(limits.to_record()) == limits and Limits().text == "full" and Limits().full
    assert Limits(iterations=200).order < Limits(iterations=30).order and Limits().order == float("-inf")
    assert Cell("left", "carracing-ppo-bc", "random", iterations=30).limits().full  # random does not iterate
    entry = {"attack": {"name": "targeted", "params": {"iterations": 1000}}, "victim": {"name": "carracing-ppo-bc"},
             "budget": limits.to_record(), "fit_seeds": [0], "eval_seeds": [0, 1]}
    back = Cell.from_entry(entry, "left")
    assert (back.iterations, back.budget_victim_frames, back.eval_seeds) == (30, 5000, (0, 1))
    with pytest.raises(ValueError, match=r"budget \['flops'\] is not accepted; known: iterations, seconds"):
        Limits.from_record({"flops": 3})
    with pytest.raises(ValueError, match="budget iterations=0 is not accepted"):
        Limits(iterations=0)


def test_a_cell_result_holds_its_cell_typed_and_round_trips_through_json():
    from roadside.bench.grid import Cell
    from roadside.bench.results import CellResult

    cell = Cell("left", "carracing-ppo-bc", "targeted", (("epsilon", 0.5),), (0, 1), None, 30, 0,
                budget_victim_frames=5000)
    res = fake_result(cell, 3.0)
    back = CellResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert back == res and back.cell == cell and back.cell.key() == cell.key()
    assert back.cell.limits().to_record() == {"iterations": 30, "victim_frames": 5000}


def test_the_shipped_pages_and_tables_are_what_build_makes_of_the_shipped_entries(tmp_path):
    """Nothing generated is edited by hand or left stale: building the shipped entries again
    gives the tracked tables, front page and entry pages byte for byte."""
    from roadside.leaderboard.figures import existing_figures
    from roadside.paths import CHECKOUT_LEADERBOARD

    if not (CHECKOUT_LEADERBOARD / "entries").is_dir():
        pytest.skip("no checkout leaderboard")
    build(CHECKOUT_LEADERBOARD / "entries", tmp_path, figures=existing_figures())
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    shipped = [CHECKOUT_LEADERBOARD / p for p in made]
    stale = [str(p) for p, s in zip(made, shipped) if not s.exists() or s.read_bytes() != (tmp_path / p).read_bytes()]
    assert not stale, f"regenerate with `roadside leaderboard build`: {stale}"
    extra = sorted(p.name for p in (CHECKOUT_LEADERBOARD / "site").glob("*.html") if not (tmp_path / "site" / p.name).exists())
    assert not extra, f"pages of entries that are gone: {extra}"


def test_a_difference_report_leaves_out_metrics_that_are_nan_on_the_same_starts(capsys):
    """A metric undefined on a start (``time_to_success`` where the target was not hit) is NaN in
    both runs: not a difference. Only the starts where both are defined give the gap, and a NaN
    on one side only is named."""
    from roadside.leaderboard.record import report_differences

    nan = float("nan")
    old = {"scenarios": {"s": {"per_seed": {"a": [1.0, nan], "b": [nan, nan], "c": [1.0, 2.0]}}}}
    new = {"scenarios": {"s": {"per_seed": {"a": [1.5, nan], "b": [nan, nan], "c": [1.0, nan]}}}}
    report_differences("e", old, new, {"s": ["per_seed.a"]}, replace=False)
    err = capsys.readouterr().err
    assert "s: a max |Δ| 0.5, c max |Δ| 0 (NaN on one side)" in err and " b " not in err
