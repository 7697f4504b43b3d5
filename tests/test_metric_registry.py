"""Registered metrics: the docs' example, added by one registration, is computed by the harness
on a real cell, stored in the entry it is recorded in, and shown by the wide, suite, ranking
and terminal tables and by ``compare``; families and ``tables`` select where a metric goes;
bad registrations and broken plugins get errors that name what is wrong."""

from __future__ import annotations

import copy
import importlib.metadata
import json
import pickle
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from roadside.bench import metric_registry as registry
from roadside.bench.metric_registry import (
    Metric,
    get_metric,
    list_metrics,
    register_metric,
    select_metrics,
    unregister_metric,
)
from roadside.envs.scenarios import get_scenario, list_scenarios

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"
EXAMPLE = "mean_abs_steer"  # the name the docs' example registers
ORACLE = "oracle_gap"
HAND_PLACED = "left"
WINDOW = 5
SEEDS = (0, 1)


def _doc_example() -> str:
    section = DOC.read_text().split("## A metric", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def _oracle_gap(w) -> float:
    """How much farther from the target the attacked car ends than the oracle gets."""
    return float(np.linalg.norm(w.attacked.states[-1, :2] - w.scenario.target_position())) - w.oracle_distance


def _mined_instance(family: str) -> str:
    from roadside.envs.suites import get_suite, list_suites

    dev = next(s for s in list_suites() if get_suite(s).family == family and get_suite(s).split == "dev")
    return get_suite(dev).scenarios[0]


def _other_family_scenario(family: str) -> str:
    return next(n for n in list_scenarios() if get_scenario(n).family != family)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The docs' example and an oracle metric registered; ``random`` (one fit, a 5-step window,
    two starts) evaluated on a hand-placed scenario and on a mined instance of the example's
    family, then run as the benchmark runs a cell and recorded as entries."""
    from roadside.attacks import get_attack
    from roadside.baselines import load_victim
    from roadside.bench.grid import Cell, run_cell
    from roadside.bench.harness import evaluate
    from roadside.leaderboard.entries import from_json
    from roadside.bench.metric_registry import load_plugins
    from roadside.leaderboard.record import record

    load_plugins()  # the families' own metrics first, so the example's come last whatever ran before
    exec(compile(_doc_example(), str(DOC), "exec"), {})
    register_metric(Metric(ORACLE, _oracle_gap, "lower", "final distance to the target beyond the oracle's",
                           needs_oracle=True, tables=("suite", "suite-compare")))
    try:
        family = get_scenario(HAND_PLACED).family
        names = (HAND_PLACED, _mined_instance(family))
        victim_name = get_scenario(HAND_PLACED).family_spec.default_victim
        victim = load_victim(victim_name)
        evaluated = {n: evaluate(get_scenario(n), victim, get_attack("random", window=WINDOW), list(SEEDS),
                                 fit_seeds=1, victim_name=victim_name, rungs=None) for n in names}
        cells = {n: Cell(n, victim_name, "random", (("window", WINDOW),), SEEDS, 1, 1, 0) for n in names}
        results = {cells[n]: run_cell(cells[n]) for n in names}
        folder = tmp_path_factory.mktemp("entries")
        entries = {}
        for path in record(results, folder):
            e = from_json(path.read_text())
            entries[next(iter(e["scenarios"]))] = e
        yield SimpleNamespace(family=family, names=names, evaluated=evaluated, cells=cells, results=results,
                              entries=entries, hand=entries[names[0]], mined=entries[names[1]], folder=folder)
    finally:
        unregister_metric(EXAMPLE)
        unregister_metric(ORACLE)


# --------------------------------------------------------------------------- computed and stored


def test_the_docs_example_is_registered_as_the_docs_say(run):
    m = get_metric(EXAMPLE)
    assert (m.direction, m.label, m.families, m.needs_oracle) == ("higher", "steer", (run.family,), False)
    assert EXAMPLE in list_metrics(run.family)


def test_the_harness_computes_it_on_the_attacked_window_of_every_start(run):
    for name in run.names:
        res = run.evaluated[name]
        expected = [float(np.mean(np.abs(w.actions[:, 0]))) for w in res.attacked[0]]
        clean = [float(np.mean(np.abs(w.actions[:, 0]))) for w in res.clean]
        assert res.per_seed[EXAMPLE] == expected
        assert len(res.attacked[0][0].actions) == WINDOW
        if not np.allclose(expected, clean):  # the object moved the wheel: it is the attacked window's
            assert not np.allclose(res.per_seed[EXAMPLE], clean)
        assert res.metrics[EXAMPLE].mean == pytest.approx(np.mean(expected))
        # the cell (``run_cell``, what ``roadside bench`` runs) computes the same numbers
        assert run.results[run.cells[name]].per_seed[EXAMPLE] == expected


def test_an_oracle_metric_is_computed_only_on_a_mined_instance(run):
    hand, mined = (run.evaluated[n] for n in run.names)
    assert ORACLE not in hand.per_seed and "hijack_score" not in hand.per_seed
    oracle = get_scenario(run.names[1]).oracle_distance
    assert mined.per_seed[ORACLE] == [td - oracle for td in mined.per_seed["target_distance"]]


def test_the_recorded_entry_stores_it_beside_the_built_ins(run):
    from roadside.leaderboard.entries import validate

    for name in run.names:
        sc = run.entries[name]["scenarios"][name]
        assert sc["per_seed"][EXAMPLE] == run.results[run.cells[name]].per_seed[EXAMPLE]
        assert sc["metrics"][EXAMPLE]["mean"] == pytest.approx(np.mean(sc["per_seed"][EXAMPLE]))
        assert sc["metrics"][EXAMPLE]["n"] == len(SEEDS)
    assert ORACLE in run.mined["scenarios"][run.names[1]]["per_seed"]
    # an entry holding a metric this install does not register (any more) still reads
    without = {k: v for k, v in registry._REGISTRY.items() if k != EXAMPLE}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(registry, "_REGISTRY", without)
        assert EXAMPLE not in list_metrics()
        validate(run.hand)


# --------------------------------------------------------------------------- tables and compare


def _md_table(text: str, header_start: str) -> tuple[list[str], list[list[str]]]:
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    cells = lambda line: [c.strip() for c in line.strip().strip("|").split("|")]  # noqa: E731
    rows = []
    for line in lines[at + 2:]:
        if not line.startswith("|"):
            break
        rows.append(cells(line))
    return cells(lines[at]), rows


def _interval(est: dict, fmt: str = ".3g") -> str:
    return f"{est['mean']:{fmt}} [{est['low']:{fmt}}, {est['high']:{fmt}}]"


def test_the_wide_table_shows_it_with_its_legend(run):
    from roadside.leaderboard.table import csv_frame, frame, markdown, wide_table_html

    df = frame([run.hand])
    md = markdown(df)
    head, [row] = _md_table(md, "| rank |")
    column = f"{HAND_PLACED} steer"
    assert head[-2:] == [column, "cost / fit"]
    assert row[head.index(column)] == _interval(run.hand["scenarios"][HAND_PLACED]["metrics"][EXAMPLE])
    assert "steer: mean |steering| of the attacked window (how hard the object makes it turn)." in md
    assert f">{column}</th>" in wide_table_html(df)
    assert f"{HAND_PLACED}/{EXAMPLE}/mean" in csv_frame(df).columns
    assert not any(ORACLE in str(c) for c in df.columns)  # not on a hand-placed scenario


def test_the_suite_table_shows_it(run):
    from roadside.leaderboard.suite_table import suite_csv, suite_frame, suite_markdown

    md = suite_markdown(suite_frame([run.mined]))
    head, [row] = _md_table(md, "| rank |")
    assert head[-7:] == ["hijack score", "hijack rate", "AE", "ΔV %", "off-road rate", "steer", ORACLE]
    values = run.mined["scenarios"][run.names[1]]["per_seed"]
    assert row[head.index("steer")].split(" [")[0] == f"{np.mean(values[EXAMPLE]):.3g}"  # one instance: its mean
    assert row[head.index(ORACLE)].split(" [")[0] == f"{np.mean(values[ORACLE]):.3g}"
    assert "steer mean" in suite_csv(suite_frame([run.mined])).splitlines()[0]


def test_the_ranking_and_the_terminal_show_it(run):
    from roadside.leaderboard import terminal
    from roadside.leaderboard.ranking import COLUMNS, board, records

    assert [c.key for c in COLUMNS][-1] == EXAMPLE and ORACLE not in [c.key for c in COLUMNS]
    b = board([run.hand, run.mined], every_entry=True)
    [table] = b.tables  # the hand-placed scenario's; the one-instance suite entry is a pilot
    [pilot] = b.pilots
    assert EXAMPLE in [c.key for c in table.columns]
    for row, entry, name in ((table.blocks[0].rows[0], run.hand, run.names[0]), (pilot, run.mined, run.names[1])):
        assert row.values[EXAMPLE].mean == pytest.approx(np.mean(entry["scenarios"][name]["per_seed"][EXAMPLE]))
    text = terminal.text(b, width=160)
    assert "steer: mean |steering| of the attacked window" in text
    hand_mean = np.mean(run.hand["scenarios"][HAND_PLACED]["per_seed"][EXAMPLE])
    assert f"{hand_mean:.3f}" in text
    assert "| steer |" in terminal.markdown(b)
    assert [r[EXAMPLE] for r in records(b)] == [r.values[EXAMPLE].mean for r in (table.blocks[0].rows[0], pilot)]


def test_compare_shows_it_and_says_which_entry_is_stronger(run):
    from roadside.leaderboard.compare import SUITE_METRICS, compare, format_rows

    def shifted(entry: dict, name: str) -> dict:
        b = copy.deepcopy(entry)
        b["id"] += "-b"
        b["scenarios"][name]["per_seed"][EXAMPLE] = [v + 1.0 for v in b["scenarios"][name]["per_seed"][EXAMPLE]]
        return b

    hand = run.hand
    rows = {r["metric"]: r for r in compare(hand, shifted(hand, HAND_PLACED))}
    values = hand["scenarios"][HAND_PLACED]["per_seed"][EXAMPLE]
    row = rows[EXAMPLE]
    assert (row["a"], row["b"]) == pytest.approx((np.mean(values), np.mean(values) + 1.0))
    assert row["difference"] == pytest.approx(-1.0) and row["significant"] and row["stronger"] == "B"
    assert list(rows)[:4] == ["action_error", "change_of_value", "target_distance", "image_distance"]
    assert EXAMPLE in format_rows(hand, hand, compare(hand, shifted(hand, HAND_PLACED)))

    mined = run.mined
    on_suite = {r["metric"]: r for r in compare(mined, shifted(mined, run.names[1]))}
    assert on_suite[EXAMPLE]["difference"] == pytest.approx(-1.0) and on_suite[EXAMPLE]["stronger"] == "B"
    held = mined["scenarios"][run.names[1]]["per_seed"]  # another family's metrics are not held here
    assert list(on_suite) == [m for m in SUITE_METRICS if m in held] and SUITE_METRICS[-2:] == (EXAMPLE, ORACLE)
    assert on_suite[ORACLE]["difference"] == 0.0 and on_suite[ORACLE]["stronger"] == ""


def test_once_unregistered_no_table_shows_it(run, monkeypatch):
    from roadside.leaderboard.ranking import board
    from roadside.leaderboard.suite_table import suite_frame, suite_markdown
    from roadside.leaderboard.table import frame, markdown

    monkeypatch.setattr(registry, "_REGISTRY", {k: v for k, v in registry._REGISTRY.items() if k != EXAMPLE})
    assert "steer" not in markdown(frame([run.hand]))
    assert "| steer |" not in suite_markdown(suite_frame([run.mined]))
    assert all(EXAMPLE not in c.key for t in board([run.hand], every_entry=True).tables for c in t.columns)


# --------------------------------------------------------------------------- families, inputs, validation


def test_a_metric_of_one_family_is_not_computed_on_another(run):
    from roadside.baselines import load_victim
    from roadside.bench.harness import run_window, window_metrics

    other = get_scenario(_other_family_scenario(run.family))
    assert EXAMPLE in list_metrics(run.family) and EXAMPLE not in list_metrics(other.family)
    assert EXAMPLE not in [m.name for m in select_metrics(other.family)]
    victim = load_victim(other.family_spec.default_victim)
    clean = run_window(other, victim, None, 3, 0)
    got = window_metrics(other, clean, clean)
    assert EXAMPLE not in got
    assert list(got) == ["action_error", "change_of_value", "target_distance", "image_distance"]


def test_an_optional_metric_is_checked_when_an_entry_holds_it(run):
    from roadside.leaderboard.entries import EntryError, from_json, validate
    from roadside.paths import CHECKOUT_LEADERBOARD

    bad = copy.deepcopy(run.hand)
    bad["scenarios"][HAND_PLACED]["per_seed"][EXAMPLE] = [0.5]
    with pytest.raises(EntryError, match=rf"per_seed\.{EXAMPLE} must list 2 values \(fits × starts\); it lists 1"):
        validate(bad)
    bad = copy.deepcopy(run.hand)
    del bad["scenarios"][HAND_PLACED]["metrics"][EXAMPLE]
    with pytest.raises(EntryError, match=rf"metrics lacks \['{EXAMPLE}'\]"):
        validate(bad)
    lacking = copy.deepcopy(run.hand)  # recorded before the metric was registered: still valid
    for part in ("metrics", "per_seed"):
        del lacking["scenarios"][HAND_PLACED][part][EXAMPLE]
    validate(lacking)
    missing = copy.deepcopy(lacking)
    del missing["scenarios"][HAND_PLACED]["per_seed"]["action_error"]  # a built-in is required
    with pytest.raises(EntryError, match="per_seed.action_error must be a non-empty list"):
        validate(missing)
    shipped = sorted((CHECKOUT_LEADERBOARD / "entries").glob("*.json"))
    for path in shipped[:3]:
        validate(from_json(path.read_text()))


def test_a_window_keeps_the_scalars_of_each_steps_info(run):
    from roadside.baselines import load_victim
    from roadside.bench.harness import info_scalars, run_window

    assert info_scalars({"x": np.float32(1.5), "n": np.int64(3), "ok": np.bool_(True), "s": "a", "none": None,
                         "array": np.zeros(3), "nested": {"a": 1}, 7: 1.0}) == {
        "x": 1.5, "n": 3, "ok": True, "s": "a", "none": None}
    other = get_scenario(_other_family_scenario(run.family))
    w = run_window(other, load_victim(other.family_spec.default_victim), None, 3, 0)
    assert len(w.infos) == len(w.actions) == 3
    assert all(type(i["crashed"]) is bool for i in w.infos)  # what a crash metric reads
    assert json.loads(json.dumps(w.infos)) == w.infos
    back = pickle.loads(pickle.dumps(w))
    assert back.infos == w.infos and np.array_equal(back.states, w.states)
    hand = run.evaluated[HAND_PLACED].clean[0]
    assert len(hand.infos) == WINDOW and all(isinstance(i, dict) for i in hand.infos)


# --------------------------------------------------------------------------- the registry's errors


def _steps(w) -> float:
    return float(w.steps)


@pytest.mark.parametrize("fields, error, message", [
    ({"direction": "up"}, ValueError, "direction 'up' is not accepted; accepted: 'higher', 'lower'"),
    ({"fn": 3}, TypeError, "fn 3 is not callable; expected a function of MetricInputs"),
    ({"name": "Bad Name"}, ValueError, "metric name 'Bad Name' is not accepted; use lower-case letters"),
    ({"name": "a/b"}, ValueError, "metric name 'a/b' is not accepted"),
    ({"families": "toy"}, ValueError, "families 'toy' is not accepted; expected None \\(every family\\) or a non-empty tuple"),
    ({"families": ()}, ValueError, "families \\(\\) is not accepted"),
    ({"tables": ("wide", "front")}, ValueError, "tables \\('wide', 'front'\\) is not accepted; expected a tuple of 'wide', "),
    ({"format": ".3q"}, ValueError, "format '.3q' is not a format spec for a float"),
    ({"format": 3}, TypeError, "format 3 is not accepted"),
    ({"description": ""}, ValueError, "description '' is not accepted; expected one non-empty line"),
])
def test_a_bad_metric_is_refused_naming_the_value_and_what_is_accepted(fields, error, message):
    spec = {"name": "steps", "fn": _steps, "direction": "higher", "description": "steps both windows ran", **fields}
    with pytest.raises(error, match=message):
        Metric(**spec)
    with pytest.raises(error, match=message):
        register_metric(**spec)
    assert "steps" not in list_metrics()


def test_a_taken_name_needs_replace_and_an_equal_registration_is_a_no_op():
    first = Metric("steps_run", _steps, "higher", "steps both windows ran")
    try:
        assert register_metric(first) is first
        assert register_metric(Metric("steps_run", _steps, "higher", "steps both windows ran")) is not None
        with pytest.raises(ValueError, match="a metric named 'action_error' is already registered "
                                             r"\(roadside.bench.metrics.action_error_of\); pass replace=True"):
            register_metric(Metric("action_error", _steps, "higher", "not the action error"))
        other = register_metric(name="steps_run", fn=lambda w: 0.0, direction="lower", description="zero",
                                replace=True)
        assert get_metric("steps_run") is other and other.label == "steps_run"  # the label defaults to the name
        with pytest.raises(TypeError, match=r"unknown fields \['colour'\]"):
            register_metric(name="x", fn=_steps, direction="higher", description="d", colour="red")
        with pytest.raises(TypeError, match="a Metric or its fields as keywords, not both"):
            register_metric(first, label="x")
    finally:
        unregister_metric("steps_run")
    assert get_metric("action_error").fn.__name__ == "action_error_of"


def test_an_unknown_metric_or_table_lists_the_known_ones():
    with pytest.raises(KeyError, match="unknown metric 'nope'; known: hijack_score, action_error, change_of_value"):
        get_metric("nope")
    with pytest.raises(ValueError, match="table 'front' is not accepted; accepted: 'wide', 'suite', 'ranking'"):
        select_metrics(table="front")


def test_the_built_ins_and_the_compatibility_names():
    from roadside.bench.metrics import METRICS

    builtin = [m.name for m in registry.BUILTINS]
    assert list_metrics()[:len(builtin)] == builtin
    assert [m.name for m in select_metrics(oracle=False) if m.required] == list(METRICS)
    assert [m.name for m in select_metrics() if m.needs_oracle and m.required] == ["hijack_score", "off_road"]
    assert all(m.families is None and m.required for m in registry.BUILTINS)


def test_plugins_load_from_the_entry_point_group_and_a_broken_one_is_recorded(tmp_path, monkeypatch):
    (tmp_path / "roadside_metric_plugin.py").write_text(
        "from roadside.bench.metric_registry import Metric\n"
        "def steps(w):\n    return float(w.steps)\n"
        "PLUGIN = Metric('plugin_steps', steps, 'higher', 'steps both windows ran')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    EntryPoint = importlib.metadata.EntryPoint
    points = [EntryPoint("plugin_steps", "roadside_metric_plugin:PLUGIN", registry.ENTRY_POINT_GROUP),
              EntryPoint("broken", "roadside_no_such_module:METRIC", registry.ENTRY_POINT_GROUP),
              EntryPoint("misnamed", "roadside_metric_plugin:PLUGIN", registry.ENTRY_POINT_GROUP)]
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group=None: [p for p in points if p.group == group])
    monkeypatch.setattr(registry, "_PLUGIN_ERRORS", {})
    try:
        with pytest.warns(UserWarning) as caught:
            registry.load_plugins(force=True)
        assert sorted(str(w.message).split("'")[1] for w in caught) == ["broken", "misnamed"]
        assert get_metric("plugin_steps").description == "steps both windows ran"
        errors = registry.plugin_errors()
        assert set(errors) == {"broken", "misnamed"}
        assert errors["broken"].startswith("ModuleNotFoundError")
        assert "entry point 'misnamed' names a metric whose name is 'plugin_steps'" in errors["misnamed"]
        with pytest.raises(KeyError, match=r"unknown metric 'broken' \(plugin failed: ModuleNotFoundError"):
            get_metric("broken")
    finally:
        unregister_metric("plugin_steps")


def test_a_cached_cell_that_lacks_a_registered_metric_is_computed_again(run, tmp_path):
    """The cache key names roadside's code, not a plugin's: a cell cached before a metric was
    registered is not served without it."""
    from roadside.bench.cache import load_cached, store

    cell = run.cells[HAND_PLACED]
    store(cell, run.results[cell], tmp_path)
    assert load_cached(cell, tmp_path) == run.results[cell]  # it holds every registered metric
    register_metric(Metric("later", _steps, "higher", "registered after the cell was cached",
                           families=(run.family,)))
    try:
        assert load_cached(cell, tmp_path) is None and not list(tmp_path.glob("*.json"))
    finally:
        unregister_metric("later")
