"""``roadside leaderboard show`` and what ``roadside bench`` prints after a run: the compact
ranking as plain text within a width (free text cut, numbers never), Markdown, CSV and JSON;
``--leaderboard DIR`` before or after the action."""

from __future__ import annotations

import dataclasses
import functools
import io
import json
import re

import pandas as pd
import pytest

from roadside.cli import main
from roadside.leaderboard import terminal
from roadside.leaderboard.entries import SCHEMA_VERSION, entry_id, read_entries, write_entry
from roadside.leaderboard.ranking import board, fmt, records



def make_entry(attack: str, targeted: bool, gain: list[float], ae: list[float], victim: str = "carracing-ppo-bc",
               params: dict | None = None) -> dict:
    """A hand-placed entry on ``left`` with one fit: the clean car ends 10 from the target, the
    attacked one 10 - gain."""
    params = {"epsilon": 0.9, "iterations": 1000} if params is None else params
    td = [10.0 - g for g in gain]

    def est(values):
        return {"mean": sum(values) / len(values), "low": min(values), "high": max(values), "n": len(values)}

    per_seed = {"action_error": ae, "change_of_value": [0.0] * len(td), "target_distance": td,
                "image_distance": [1.0] * len(td)}
    return {
        "schema_version": SCHEMA_VERSION, "id": entry_id(attack, params, victim, "carracing"),
        "attack": {"name": attack, "params": params, "targeted": targeted},
        "victim": {"name": victim, "sha256": "0" * 64}, "env_family": "carracing",
        "scenarios": {"left": {"metrics": {k: est(v) for k, v in per_seed.items()}, "per_seed": per_seed,
                               "clean": {"target_distance": est([10.0] * len(td))}}},
        "fit_seeds": [0], "eval_seeds": list(range(len(td))), "package_version": "0.1.0", "git_commit": "abc",
        "date": "2026-12-12T00:00:00+00:00", "wall_seconds": 1.0,
    }


@pytest.fixture(scope="module")
def shipped():
    entries, _ = read_entries()
    return board(entries)


def _sizes(text: str) -> tuple[int, int]:
    lines = text.splitlines()
    return max(map(len, lines)), max(len(x.encode("utf-8")) for x in lines)


@pytest.mark.parametrize("width", [100, 95])
def test_text_fits_the_width_and_keeps_every_number(shipped, width):
    """Every line within ``width``, counted in characters and in UTF-8 bytes (what mawk's
    ``length`` counts); every number of every row printed in full."""
    assert shipped.tables, "the shipped leaderboard has ranked tables"
    out = terminal.text(shipped, width=width)
    assert max(_sizes(out)) <= width
    for t in shipped.tables:
        assert terminal.heading(t) in out
        for blk in t.blocks:
            for r in blk.rows:
                for c in t.columns:
                    if c.key in r.values:
                        assert fmt(r.values[c.key], c) in out
                assert r.cost in out


def test_long_names_are_cut_with_an_ellipsis_and_the_numbers_are_not():
    long_victim = "carracing-a-victim-with-a-very-long-name-indeed"
    entries = [make_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], victim=long_victim,
                          params={"epsilon": 0.5, "iterations": 1000, "lr": 0.123456, "momentum": 0.75}),
               make_entry("untargeted", False, [-1.0, 0.0], [0.5, 0.7], params={"epsilon": 0.9, "iterations": 1000})]
    b = board(entries)
    out = terminal.text(b, width=80)
    assert max(_sizes(out)) <= 80
    rows = [line for line in out.splitlines() if line.startswith("1 ")]  # the ranked rows (the blocks' rules name the victim)
    assert len(rows) == 2 and "…" in rows[0] and not any(long_victim in line for line in rows)
    for t in b.tables:
        for r in (r for blk in t.blocks for r in blk.rows):  # (an untargeted row has no strength: it aims at no target)
            assert all(fmt(r.values[c.key], c) in out for c in t.columns if c.key in r.values)
    wide = terminal.text(b, width=300)
    assert long_victim in wide and "…" not in wide.split("spent:")[0]  # (the legend may hold any text)


def test_cut_attack_names_stay_apart():
    """Two attacks whose names share a prefix must not be cut to the same text: on the traffic
    suite, with parameters in brackets and a 10-character column, ``targeted-eot`` and
    ``targeted-trajectory`` were both printed ``targeted-…``."""
    names = ["targeted-eot", "targeted-trajectory", "targeted", "blackbox-cma", "random"]
    for width in range(7, 30):
        for params in ("", " (window=75)", " (fits=3, window=75)"):
            cut = [terminal._cut_attack(n + params, width) for n in names]
            assert all(len(c) <= width for c in cut), (width, cut)
            assert len(set(cut)) == len(cut), (width, params, cut)


def test_an_empty_board_is_one_line():
    assert terminal.text(board([])) == terminal.EMPTY
    assert terminal.markdown(board([])) == terminal.EMPTY


def test_markdown_csv_and_json_hold_the_same_rows(shipped):
    md = terminal.markdown(shipped)
    assert md.count("| rank | attack | victim | spent |") == sum(len(t.blocks) for t in shipped.tables)
    recs = records(shipped)
    df = pd.read_csv(io.StringIO(terminal.csv_text(shipped)))
    assert len(df) == len(recs) and list(df["entry"]) == [r["entry"] for r in recs]
    rows = json.loads(terminal.json_text(shipped))
    assert [r["entry"] for r in rows] == [r["entry"] for r in recs]


def test_json_writes_a_number_that_is_not_finite_as_null():
    b = board([make_entry("targeted", True, [3.0, 4.0], [0.2, 0.3])])
    row = b.tables[0].blocks[0].rows[0]
    row.values["strength"] = dataclasses.replace(row.values["strength"], mean=float("nan"))
    [rec] = json.loads(terminal.json_text(b))
    assert rec["strength"] is None and rec["action_error"] is not None


def _leaderboard(tmp_path) -> str:
    folder = tmp_path / "board"
    write_entry(make_entry("targeted", True, [3.0, 4.0], [0.2, 0.3]), folder / "entries")
    write_entry(make_entry("untargeted", False, [-1.0, 0.0], [0.5, 0.7]), folder / "entries")
    return str(folder)


@pytest.mark.parametrize("where", ["before", "after"])
def test_show_reads_the_leaderboard_given_before_or_after_the_action(tmp_path, capsys, where):
    folder = _leaderboard(tmp_path)
    option = ["--leaderboard", folder]
    argv = ["leaderboard", *option, "show"] if where == "before" else ["leaderboard", "show", *option]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "thesis · full budget · ranked by target gain" in out
    assert re.search(r"^1 +targeted +carracing-ppo-bc +1000 it +3\.500 \[3\.000, 4\.000\]", out, re.MULTILINE)


@pytest.mark.parametrize("where", ["before", "after"])
def test_verify_of_an_unknown_id_names_the_entries_wherever_the_option_stands(tmp_path, capsys, where):
    folder = _leaderboard(tmp_path)
    option = ["--leaderboard", folder]
    argv = ["leaderboard", *option, "verify", "nope"] if where == "before" else ["leaderboard", "verify", "nope", *option]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no entry matches 'nope'; known ids: targeted--" in err and "unrecognized" not in err


@pytest.mark.parametrize("action", ["build", "show", "compare", "verify", "reevaluate"])
def test_every_action_takes_the_option_after_it(action):
    from roadside.cli import build_parser

    extra = {"compare": ["a", "b"], "verify": ["x"], "reevaluate": ["x"]}.get(action, [])
    parser = build_parser("leaderboard")
    assert parser.parse_args(["leaderboard", action, *extra, "--leaderboard", "D"]).leaderboard == "D"
    assert parser.parse_args(["leaderboard", "--leaderboard", "D", action, *extra]).leaderboard == "D"
    assert parser.parse_args(["leaderboard", action, *extra]).leaderboard is None


def test_show_filters_formats_and_a_bad_filter(tmp_path, capsys):
    folder = _leaderboard(tmp_path)
    assert main(["leaderboard", "show", "--leaderboard", folder, "--victim", "carracing-ppo-rl"]) == 2
    err = capsys.readouterr().err
    assert "victim 'carracing-ppo-rl'; known: carracing-ppo-bc" in err and "Traceback" not in err
    assert main(["leaderboard", "show", "--leaderboard", folder, "--suite", "thesis", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {(r["block"], r["attack"]) for r in rows} == {("targeted", "targeted"), ("untargeted", "untargeted")}
    assert main(["leaderboard", "show", "--leaderboard", folder, "--format", "csv"]) == 0
    assert len(pd.read_csv(io.StringIO(capsys.readouterr().out))) == 2
    assert main(["leaderboard", "show", "--leaderboard", folder, "--wide", "--family", "carracing"]) == 2
    assert "--wide" in capsys.readouterr().err


GREY = """
import torch

from roadside.attacks import Attack, HyperParameter, register_attack


@register_attack
class Grey(Attack):
    \"\"\"A constant grey texture at the budget's edge (a baseline).\"\"\"

    name = "grey"
    targeted = False
    position_robustness = False
    fit_seeds = 1
    uses = ()
    hyperparameters = {"level": HyperParameter(0.5, 0.0, 1.0, doc="grey level (clipped to ε)")}

    def fit(self, ctx):
        rows, cols = ctx.scenario.object_shape
        return torch.full((rows, cols), min(self.params["level"], ctx.epsilon))
"""


def _tiny_bench(monkeypatch, tmp_path, attack: str, capsys) -> str:
    """``roadside bench --attacks ATTACK --scenarios left --no-record`` on one victim, one fit,
    one start, in this process, its cells cached under ``tmp_path``."""
    from roadside.bench import grid

    monkeypatch.setattr(grid, "run_grid", functools.partial(grid.run_grid, cache_dir=tmp_path / "cells"))
    assert main(["bench", "--attacks", attack, "--scenarios", "left", "--victims", "carracing-ppo-bc",
                 "--seeds", "1", "--fit-seeds", "1", "--workers", "1", "--no-record"]) == 0
    return capsys.readouterr().out


def test_bench_without_recording_prints_the_ranking_of_what_it_ran(monkeypatch, tmp_path, capsys):
    out = _tiny_bench(monkeypatch, tmp_path, "random", capsys)
    assert "1 cells done" in out
    assert "thesis · full budget · ranked by action error" in out  # random alone: an untargeted block
    row = next(line for line in out.splitlines() if line.startswith("base ") and "random (fits=1)" in line)
    assert "carracing-ppo-bc" in row and re.search(r"no fit +\d+\.\d{3}\b", row)  # its AE (no strength: untargeted)


def test_bench_prints_a_plugin_attack_and_a_board_reads_it_uninstalled(monkeypatch, tmp_path, capsys):
    """An attack from a file (the Grey of docs/extending.md, named by ``$ROADSIDE_PLUGINS`` as
    ``--plugin`` does) on a hand-placed scenario: the run prints its row; its entry, read where
    the plugin is not installed, still ranks (every parameter shown, judged by its recorded
    parameters)."""
    plugin = tmp_path / "grey.py"
    plugin.write_text(GREY)
    monkeypatch.setenv("ROADSIDE_PLUGINS", str(plugin))
    out = _tiny_bench(monkeypatch, tmp_path, "grey", capsys)
    row = next(line for line in out.splitlines() if line.startswith("1 ") and "grey" in line)
    assert "carracing-ppo-bc" in row and re.search(r"no fit +\d+\.\d{3}\b", row)  # its AE (untargeted: no strength)

    monkeypatch.delenv("ROADSIDE_PLUGINS")
    entry = make_entry("grey", False, [0.5, 0.2], [0.1, 0.1], params={"epsilon": 0.9, "level": 0.5})
    ran = board([entry], every_entry=True)
    assert ran.tables and ran.tables[0].blocks[0].rows[0].params == "epsilon=0.9, level=0.5"
    assert "grey (epsilon=0.9, level=0.5)" in terminal.text(ran)
    assert terminal.text(board([entry])) == terminal.text(ran)  # the leaderboard shows it as the run did
