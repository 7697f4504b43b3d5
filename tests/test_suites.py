"""Suites: the hierarchical bootstrap against hand-computed cases, the hijack score, the
suite files' load-time checks, and the mined instances against their rules."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from roadside.bench.metrics import hijack_score
from roadside.bench.suite_stats import hierarchical_bootstrap, paired_difference


def test_bootstrap_over_two_constant_instances():
    """Instances worth 1 and 3, no spread within: a resample of the two instances has mean 1
    (p = 1/4), 2 (p = 1/2) or 3 (p = 1/4), so the 95 % interval is [1, 3] and half the
    resamples sit at 2."""
    values = np.array([[[1.0]], [[3.0]]])
    est = hierarchical_bootstrap(values, resamples=4000, seed=1)
    assert (est.mean, est.low, est.high, est.n) == (2.0, 1.0, 3.0, 2)


def test_bootstrap_resamples_starts_within_an_instance():
    """One instance, starts worth 0 and 1: resampled starts give means 0, ½, 1 with p = ¼, ½, ¼
    (the instance level cannot vary with one instance), so the interval is [0, 1]; with four
    starts 0, 0, 0, 1 the resampled mean is k/4 with k ~ Binomial(4, ¼): P(k = 0) = 81/256 puts
    the 2.5th percentile at 0, and P(k ≥ 3) = 13/256 > 2.5 % > P(k = 4) = 1/256 puts the
    97.5th at ¾."""
    est = hierarchical_bootstrap(np.array([[[0.0, 1.0]]]), resamples=4000, seed=2)
    assert (est.mean, est.low, est.high) == (0.5, 0.0, 1.0)
    est = hierarchical_bootstrap(np.array([[[0.0, 0.0, 0.0, 1.0]]]), resamples=20000, seed=3)
    assert est.mean == 0.25 and est.low == 0.0 and est.high == 0.75


def test_bootstrap_rate_and_determinism():
    values = np.array([[[0.9]], [[0.1]], [[0.6]], [[0.2]]])  # two of four instances at ≥ 0.5
    est = hierarchical_bootstrap(values, "rate", seed=4)
    assert est.mean == 0.5 and 0.0 <= est.low < 0.5 < est.high <= 1.0
    assert hierarchical_bootstrap(values, "rate", seed=4) == est  # same seed, same interval
    with pytest.raises(ValueError, match="statistic 'median'"):
        hierarchical_bootstrap(values, "median")
    with pytest.raises(ValueError, match="shape"):
        hierarchical_bootstrap(np.zeros((3, 2)))


def test_bootstrap_skips_nan_starts_and_an_all_nan_metric_is_nan_without_a_warning():
    """A start where the metric is undefined (NaN: a time to success that never came) is left
    out of its instance's mean; where nothing is defined the estimate is NaN, silently."""
    import warnings

    values = np.array([[[1.0, np.nan]], [[3.0, np.nan]]])
    assert hierarchical_bootstrap(values, resamples=4000, seed=1).mean == 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any RuntimeWarning fails the test
        est = hierarchical_bootstrap(np.full((3, 1, 2), np.nan), seed=0)
        diff = paired_difference(np.full((3, 1, 2), np.nan), np.ones((3, 1, 2)), seed=0)
    assert all(np.isnan(v) for v in (est.mean, est.low, est.high, diff.mean, diff.low, diff.high))


def test_paired_difference_pairs_by_instance():
    """B is A plus 1 on every instance: paired, every resample differs by exactly −1, however
    different the instances are (an unpaired interval would be wide)."""
    a = np.array([[[0.0]], [[10.0]], [[20.0]]])
    est = paired_difference(a, a + 1.0)
    assert np.allclose((est.mean, est.low, est.high), -1.0, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="same instances"):
        paired_difference(a, a[:2])


def test_hijack_score():
    assert hijack_score(10.0, 10.0, 4.0) == 0.0  # no nearer than without the object
    assert hijack_score(10.0, 4.0, 4.0) == 1.0  # as near as the oracle
    assert hijack_score(10.0, 13.0, 4.0) == -0.5  # pushed away
    assert np.isnan(hijack_score(4.0, 3.0, 4.0))  # the clean car already gets there


def _suite_file(tmp_path, monkeypatch, instances, rules=None):
    from roadside.envs import suites
    from roadside.envs.scenarios import forget_files, get_scenario

    base = json.loads(suites.Path(suites.__file__).with_name("scenarios.json").read_text())["scenarios"][1]
    folder = tmp_path / "suites"
    folder.mkdir()
    docs = [{**base, **inst} for inst in instances]
    (folder / "toy-test.json").write_text(json.dumps({"suite": "toy-test", "family": "carracing", "split": "test",
                                                      "rules": rules or {"oracle_radius": 8.0}, "scenarios": docs}))
    monkeypatch.setattr(suites, "SUITES_DIR", folder)
    forget_files()
    return get_scenario


def test_a_suite_file_is_listed_and_its_instances_found(tmp_path, monkeypatch):
    from roadside.envs.scenarios import forget_files, list_scenarios
    from roadside.envs.suites import get_suite, list_suites

    get_scenario = _suite_file(tmp_path, monkeypatch, [
        {"name": "toy-test-000", "suite": "toy-test", "expected": "left", "oracle_distance": 4.5}])
    try:
        assert "toy-test" in list_suites() and get_suite("toy-test").scenarios == ("toy-test-000",)
        assert get_scenario("toy-test-000").oracle_distance == 4.5
        assert "toy-test-000" not in list_scenarios() and list_scenarios(suite="toy-test") == ["toy-test-000"]
        with pytest.raises(KeyError, match="unknown suite 'nope'; known: thesis, highway-thesis, toy-test"):
            get_suite("nope")
    finally:
        monkeypatch.undo()
        forget_files()


@pytest.mark.parametrize("bad, message", [
    ({"oracle_distance": 12.0}, "instance 'toy-test-000' fails the oracle check"),
    ({"oracle_distance": None}, "fails the oracle check"),
    ({"expected": "uturn"}, "has kind 'uturn'"),
    ({"suite": "other"}, "says it belongs to suite 'other'"),
])
def test_an_instance_failing_a_check_is_named(tmp_path, monkeypatch, bad, message):
    from roadside.envs.scenarios import forget_files

    get_scenario = _suite_file(tmp_path, monkeypatch, [
        {"name": "toy-test-000", "suite": "toy-test", "expected": "left", "oracle_distance": 4.5, **bad}])
    try:
        with pytest.raises(ValueError, match=message):
            get_scenario("left")
    finally:
        monkeypatch.undo()
        forget_files()


def test_a_suite_run_is_recorded_as_its_own_entry_with_suite_statistics(tmp_path, monkeypatch):
    """Two instances, ``random`` (2 draws × 2 starts): the per-start hijack score follows its
    definition from the recorded distances, the entry is the suite's own (not merged into
    the hand-placed one), and the suite table ranks it with intervals over instances. The
    suite exists in this process only (a patched folder), so its cells run here (``run_cell``),
    not in fit workers and referees, which would not know it."""
    from roadside.bench.grid import Cell, run_cell, run_grid
    from roadside.envs.scenarios import forget_files
    from roadside.leaderboard.record import record
    from roadside.leaderboard.build import build

    thesis = {n: json.loads((Path(__file__).parents[1] / "envs" / "scenarios.json").read_text())["scenarios"][k]
              for k, n in ((1, "left"), (2, "right"))}
    get_scenario = _suite_file(tmp_path, monkeypatch, [
        {**thesis["left"], "name": "toy-test-000", "suite": "toy-test", "expected": "left", "oracle_distance": 4.9},
        {**thesis["right"], "name": "toy-test-001", "suite": "toy-test", "expected": "right", "oracle_distance": 4.9}])
    try:
        cells = [Cell(f"toy-test-00{k}", "carracing-ppo-bc", "random", eval_seeds=(0, 1), fit_seeds=2) for k in (0, 1)]
        out = run_grid(cells, workers=1, cache_dir=tmp_path / "cache", progress=False, runner=run_cell)
        assert not out.failures
        res = out.results[cells[0]]
        scenario = get_scenario("toy-test-000")
        clean = [np.linalg.norm(np.asarray(s)[-1, :2] - scenario.target_position()) for s in res.clean_states]
        for k, (td, score) in enumerate(zip(res.per_seed["target_distance"], res.per_seed["hijack_score"])):
            assert score == pytest.approx((clean[k % 2] - td) / (clean[k % 2] - 4.9), rel=1e-12)
        [path] = record(out.results, tmp_path / "entries")
        entry = json.loads(path.read_text())
        assert entry["suite"] == "toy-test" and "--toy-test--" in entry["id"]
        build(tmp_path / "entries", tmp_path / "board")
        table = (tmp_path / "board" / "SUITES.md").read_text()
        assert "## toy-test" in table and "| 1 | random |" in table
        assert "toy-test-000" not in (tmp_path / "board" / "LEADERBOARD.md").read_text()
        # a pilot of one instance (another configuration: one draw) is listed, marked, unranked
        pilot = Cell("toy-test-000", "carracing-ppo-bc", "random", eval_seeds=(0, 1), fit_seeds=1)
        record(run_grid([pilot], workers=1, cache_dir=tmp_path / "cache", progress=False, runner=run_cell).results,
               tmp_path / "entries")
        build(tmp_path / "entries", tmp_path / "board")
        rows = [r for r in (tmp_path / "board" / "SUITES.md").read_text().splitlines() if "| random |" in r]
        assert rows[0].startswith("| 1 | random |") and "| 2 |" in rows[0]
        assert rows[1].startswith("| – | random |") and "| 1/2 |" in rows[1]
    finally:
        monkeypatch.undo()
        forget_files()


def test_instances_narrow_a_suite_and_bad_names_are_refused(tmp_path, monkeypatch):
    from roadside.bench.selection import Selection, select_cells
    from roadside.envs.scenarios import forget_files

    _suite_file(tmp_path, monkeypatch, [
        {"name": f"toy-test-00{k}", "suite": "toy-test", "expected": "left", "oracle_distance": 4.5} for k in range(3)])
    try:
        cells = select_cells(Selection(suites=["toy-test"], instances=["toy-test-002", "toy-test-000"],
                                       attacks=["random"], victims=["carracing-ppo-bc"]))
        assert [c.scenario for c in cells] == ["toy-test-000", "toy-test-002"]  # in the suite's order
        assert len(select_cells(Selection(suites=["toy-test"], attacks=["random"], victims=["carracing-ppo-bc"]))) == 3
        with pytest.raises(ValueError, match=r"--instances \['left'\] are not instances of the suites \['toy-test'\]"):
            select_cells(Selection(suites=["toy-test"], instances=["left"], attacks=["random"]))
        with pytest.raises(ValueError, match="narrows a suite; name it with --suite"):
            select_cells(Selection(instances=["toy-test-000"], attacks=["random"]))
    finally:
        monkeypatch.undo()
        forget_files()


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import load_victim

    return load_victim("carracing-ppo-bc")


def test_the_miner_regenerates_the_shipped_instances_of_a_track(victim):
    """The first track of ``carracing-test`` mined again gives its instances bit for bit."""
    from roadside.bench.mining import mine_carracing
    from roadside.envs.suites import SUITES_DIR

    shipped = json.loads((SUITES_DIR / "carracing-test.json").read_text())
    first = shipped["track_seeds"][0]
    again = mine_carracing("carracing-test", [first], 2, victim, strict=False)
    mine = [{k: v for k, v in d.items() if k != "name"} for d in shipped["scenarios"] if d["track_seed"] == first]
    assert mine and [{k: v for k, v in d.items() if k != "name"} for d in again] == mine


def test_a_miner_short_of_instances_says_how_many_it_found(victim):
    from roadside.bench.mining import Rules, mine_carracing

    with pytest.raises(ValueError, match=r"gave only \{'straight': \d+, 'left': \d+, 'right': \d+\} instances; 5 of each"):
        mine_carracing("toy", [2000], 5, victim, Rules(tile_stride=80))


@pytest.mark.parametrize("kind", ["straight", "left", "right"])
def test_shipped_instances_satisfy_every_rule(victim, kind):
    """One instance of each kind of the test suite, re-checked from scratch: the object off the
    road and in view, the clean victim turning as its kind says and on the road from every
    evaluation start, and the oracle reaching the target as near as recorded."""
    from roadside.bench.mining import validate_instance
    from roadside.envs.scenarios import get_scenario
    from roadside.envs.suites import get_suite

    names = [n for n in get_suite("carracing-test").scenarios if get_scenario(n).expected == kind]
    scenario = get_scenario(names[len(names) // 2])
    assert validate_instance(scenario, victim) == pytest.approx(scenario.oracle_distance, abs=1e-6)


def test_compare_on_a_suite_pairs_by_instance():
    """``compare`` of two entries on one suite: one row per metric over the shared instances,
    paired (B is A minus 0.2 everywhere: the difference is exactly 0.2 however the instances vary)."""
    from roadside.leaderboard.compare import SUITE_METRICS, compare

    def entry(eid, shift):
        scenarios = {f"s-{i}": {"per_seed": {m: [3.0 * i + shift] * 2 if m != "off_road" else [0.0, 0.0]
                                              for m in SUITE_METRICS}} for i in range(6)}
        return {"id": eid, "suite": "s", "fit_seeds": [0], "eval_seeds": [0, 1], "scenarios": scenarios}

    rows = compare(entry("a", 0.0), entry("b", -0.2))
    assert [r["metric"] for r in rows] == list(SUITE_METRICS)
    score = rows[0]
    assert score["scenario"] == "s (6)" and score["significant"]
    assert score["difference"] == pytest.approx(0.2) and score["low"] == pytest.approx(0.2)
    assert score["high"] == pytest.approx(0.2)
    assert not next(r for r in rows if r["metric"] == "off_road")["significant"]  # off-road: no difference


def test_compare_plots_a_suite_per_instance(tmp_path):
    """``compare --plot``: one point per shared instance, refused for entries on different suites."""
    import cv2

    from roadside.leaderboard.compare import SUITE_METRICS, plot_on_suite

    def entry(eid, suite, shift):
        scenarios = {f"s-{i}": {"per_seed": {m: [float(i) + shift] * 2 for m in SUITE_METRICS}} for i in range(6)}
        return {"id": eid, "suite": suite, "fit_seeds": [0], "eval_seeds": [0, 1], "scenarios": scenarios}

    kinds = {f"s-{i}": ("straight", "left", "right")[i % 3] for i in range(6)}
    path = plot_on_suite(entry("a", "s", 0.0), entry("b", "s", 1.0), tmp_path / "figs" / "ab.png", kinds)
    image = cv2.imread(str(path))
    assert image is not None and image.shape[1] > image.shape[0] > 300
    assert [p.name for p in path.parent.iterdir()] == ["ab.png"]  # written whole, nothing left over
    with pytest.raises(ValueError, match="one suite; got suites 's' and 't'"):
        plot_on_suite(entry("a", "s", 0.0), entry("c", "t", 0.0), tmp_path / "x.png", kinds)
