"""Mistakes a newcomer makes in the first hour, each answered by one line that names the bad
value and what would be accepted: a zoo index whose card lacks a field, an action typed as a
command (``roadside verify``), a bad reference given to ``compare``, several folders given to
an action that works in one."""

from __future__ import annotations

import json

import pytest

from roadside.baselines.zoo import ZOO_DIR
from roadside.cli import HINTS, main
from roadside.leaderboard.entries import SCHEMA_VERSION, entry_id, write_entry


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------- the zoo's index
def _zoo_with(tmp_path, monkeypatch, change) -> tuple[str, str]:
    """A second zoo holding a copy of a shipped card, renamed and changed by ``change``."""
    card = dict(json.loads((ZOO_DIR / "index.json").read_text())["victims"][0])
    card["name"] = "my-victim"
    change(card)
    (tmp_path / "index.json").write_text(json.dumps({"version": 1, "victims": [card]}))
    monkeypatch.setenv("ROADSIDE_ZOO", str(tmp_path))
    return card["name"], str(tmp_path / "index.json")


@pytest.mark.parametrize("field", ["test_return", "sha256"])
def test_a_card_without_a_field_names_the_victim_the_field_and_the_file(tmp_path, monkeypatch, capsys, field):
    name, index = _zoo_with(tmp_path, monkeypatch, lambda card: card.pop(field))
    assert main(["victims"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("roadside victims: error: ")
    assert f"victim {name!r}" in line and f"lacks the field {field}" in line and index in line


def test_a_card_whose_test_return_lacks_a_number_says_which(tmp_path, monkeypatch, capsys):
    name, index = _zoo_with(tmp_path, monkeypatch, lambda card: card["test_return"].pop("std"))
    assert main(["victims"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"victim {name!r}" in line and "test_return.std" in line and index in line


def test_a_card_with_an_unknown_field_lists_the_known_ones(tmp_path, monkeypatch, capsys):
    name, index = _zoo_with(tmp_path, monkeypatch, lambda card: card.update(test_retrun=1))
    assert main(["victims"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"victim {name!r}" in line and "test_retrun" in line and "known: name, family" in line


def test_an_index_that_is_not_json_names_its_file(tmp_path, monkeypatch, capsys):
    (tmp_path / "index.json").write_text('{"victims": [')
    monkeypatch.setenv("ROADSIDE_ZOO", str(tmp_path))
    assert main(["victims"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(tmp_path / "index.json") in line and "not valid JSON" in line


# --------------------------------------------------------------------------- an action typed as a command
@pytest.mark.parametrize("action", sorted(HINTS))
def test_an_action_typed_as_a_command_is_told_where_it_lives(capsys, action):
    with pytest.raises(SystemExit) as stop:
        main([action, "x"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"invalid choice: {action!r}" in err and "'leaderboard'" in err  # argparse's own words, and the choices
    assert f"did you mean `roadside leaderboard {action}`?" in err


def test_a_command_that_exists_is_not_hinted(capsys):
    assert main(["leaderboard", "--leaderboard", "/nonexistent-board", "show"]) == 0
    assert "did you mean" not in capsys.readouterr().err


# --------------------------------------------------------------------------- compare
def make_entry(attack: str, gain: list[float], params: dict | None = None) -> dict:
    """A hand-placed ``targeted``-style entry on ``left``: the clean car ends 10 from the target,
    the attacked one ``10 - gain``."""
    params = {"epsilon": 0.9, "iterations": 1000} if params is None else params
    td = [10.0 - g for g in gain]

    def est(values):
        return {"mean": sum(values) / len(values), "low": min(values), "high": max(values), "n": len(values)}

    per_seed = {"action_error": [0.1] * len(td), "change_of_value": [0.0] * len(td), "target_distance": td,
                "image_distance": [1.0] * len(td)}
    return {
        "schema_version": SCHEMA_VERSION, "id": entry_id(attack, params, "carracing-ppo-bc", "carracing"),
        "attack": {"name": attack, "params": params, "targeted": True},
        "victim": {"name": "carracing-ppo-bc", "sha256": "0" * 64}, "env_family": "carracing",
        "scenarios": {"left": {"metrics": {k: est(v) for k, v in per_seed.items()}, "per_seed": per_seed,
                               "clean": {"target_distance": est([10.0] * len(td))}}},
        "fit_seeds": [0], "eval_seeds": list(range(len(td))), "package_version": "0.1.0", "git_commit": "abc",
        "date": "2026-12-12T00:00:00+00:00", "wall_seconds": 1.0,
    }


@pytest.fixture
def board(tmp_path) -> tuple[str, dict, dict]:
    folder = tmp_path / "board"
    a, b = make_entry("targeted", [3.0, 4.0, 3.5]), make_entry("targeted-eot", [0.5, 0.2, 0.3])
    write_entry(a, folder / "entries")
    write_entry(b, folder / "entries")
    return str(folder), a, b


@pytest.mark.parametrize("reference, says", [
    ("nope", "no entry matches 'nope'; known ids: targeted--"),
    ("targeted", "'targeted' is ambiguous; candidates: targeted--"),
    ("{a}@x", "after '@' comes a rung's iterations, a positive whole number"),
    ("{a}@30", "has no rung at 30 iterations on every scenario; its rungs: none"),
    ("missing.json", "'missing.json': no such entry file"),
])
def test_a_bad_reference_is_one_line_naming_it(board, capsys, reference, says):
    folder, a, b = board
    reference = reference.format(a=a["id"])
    assert main(["leaderboard", "compare", reference, b["id"], "--leaderboard", folder]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("roadside leaderboard compare: error: ") and says in line


def test_a_plot_of_hand_placed_entries_is_refused_naming_the_file_and_the_suites(board, capsys, tmp_path):
    folder, a, b = board
    png = str(tmp_path / "ab.png")
    assert main(["leaderboard", "compare", a["id"], b["id"], "--plot", png, "--leaderboard", folder]) == 2
    captured = capsys.readouterr()
    assert "A = " + a["id"] in captured.out  # the comparison itself was printed
    line = _one_line(captured.err)
    assert line.startswith(f"roadside leaderboard compare: error: --plot {png}: a plot needs two entries on one suite")


def test_a_folder_without_entries_is_named(board, capsys, tmp_path):
    folder, a, b = board
    assert main(["leaderboard", "--leaderboard", folder, "--leaderboard", str(tmp_path / "nothing"),
                 "compare", a["id"], b["id"]]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("roadside leaderboard compare: error: --leaderboard ") and "nothing" in line
    assert "no entries/ folder" in line


@pytest.mark.parametrize("action", [["verify", "x"], ["reevaluate", "x"], ["build"]])
def test_an_action_that_works_in_one_folder_refuses_several(board, capsys, tmp_path, action):
    folder, _, _ = board
    assert main(["leaderboard", "--leaderboard", folder, *action, "--leaderboard", str(tmp_path)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"--leaderboard is given 2 folders ({folder}, {tmp_path})" in line
    assert f"`roadside leaderboard {action[0]}` works in one" in line
