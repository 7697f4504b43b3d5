"""Every public name the docs show imports as shown, and every command-line sub-command
answers a bad argument with one line on stderr (no traceback) and exit status 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from roadside.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTED = {
    "roadside.envs": ["get_scenario", "list_scenarios", "register_scenario", "load_scenario_file", "Scenario",
                      "Family", "get_family", "list_families", "register_family"],
    "roadside.baselines": ["load_victim", "list_victims"],
    "roadside.attacks": ["Attack", "register_attack", "get_attack", "list_attacks", "Budget", "HyperParameter"],
    "roadside.attacks.worldmodel": ["load_world_model", "list_world_models"],
    "roadside.bench": ["evaluate", "Cell", "run_grid", "CellResult", "Selection", "select_cells"],
}


@pytest.mark.parametrize("module, name", [(m, n) for m, names in DOCUMENTED.items() for n in names])
def test_documented_name_imports(module, name):
    exec(f"from {module} import {name}", {})


def _doc_imports() -> list[str]:
    statements = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        if doc.exists():
            statements += re.findall(r"^\s*(from roadside[\w.]* import [\w, ]+)$", doc.read_text(), flags=re.M)
    return sorted(set(statements))


@pytest.mark.parametrize("statement", _doc_imports())
def test_every_import_in_the_docs_works(statement):
    exec(statement, {})


def test_the_gymnasium_ids_are_registered():
    import gymnasium as gym

    import roadside  # noqa: F401

    assert {"roadside/CarRacing-v0", "roadside/HighwayRoad-v0"} <= set(gym.registry)


BAD = [
    (["victims", "eval", "no-such-victim"], "unknown victim 'no-such-victim'; known victims: "),
    (["victims", "eval", "carracing-ppo-bc", "--episodes", "0"], "episodes=0 is not accepted"),
    (["scenarios", "--show", "no-such-scenario"], "unknown scenario 'no-such-scenario'; known: "),
    (["scenarios", "--family", "karting"], "unknown env family 'karting'; known: "),
    (["bench", "--seeds", "0"], "--seeds 0 is not accepted; expected an integer >= 1"),
    (["bench", "--scenarios", "nowhere"], "unknown scenarios ['nowhere']; known: "),
    (["bench", "--families", "karting"], "unknown families ['karting']; known: "),
    (["bench", "--attacks", "nope"], "unknown attacks ['nope']; known: "),
    (["bench", "--victims", "nope"], "unknown victims ['nope']; known: "),
    (["bench", "--param", "lr=fast"], "is not a number"),
    (["bench", "--param", "epsilon=1.5"], "epsilon=1.5 is out of range"),
    (["bench", "--fit-seeds", "0"], "--fit-seeds 0 is not accepted"),
    (["bench", "--workers", "0", "--attacks", "random", "--scenarios", "left"], "--workers 0 is not accepted"),
    (["bench", "--batch", "0", "--attacks", "random", "--scenarios", "left"], "--batch 0 is not accepted"),
    (["bench", "--suite", "nope", "--attacks", "random"], "unknown suites ['nope']; known: thesis"),
    (["scenarios", "--suite", "nope"], "unknown suite 'nope'; known: thesis"),
    (["scenarios", "--show"], "--show needs a scenario NAME, or --suite SUITE"),
    (["bench", "ablation", "--seeds", "-1"], "--seeds -1 is not accepted"),
    (["leaderboard", "compare", "no-such-entry", "other"], "no-such-entry"),
    (["demo", "--steps", "0"], "--steps 0 is not accepted"),
    (["bench", "--budget-seconds", "0"], "--budget-seconds 0.0 is not accepted; expected a number > 0"),
    (["bench", "--budget-victim-frames", "-5"], "--budget-victim-frames -5 is not accepted"),
    (["evaluate", "--texture", "nowhere.npy", "--scenario", "left"], "texture file nowhere.npy does not exist"),
    (["evaluate", "--texture", "x.npy", "--scenario", "nowhere"], "unknown scenario 'nowhere'"),
    (["leaderboard", "verify", "no-such-entry"], "no entry matches 'no-such-entry'"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_are_one_line_and_exit_2(argv, message, capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("ROADSIDE_CACHE", str(tmp_path))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert message in err, err


def test_the_installed_command_prints_no_traceback():
    exe = Path(sys.executable).with_name("roadside")
    proc = subprocess.run([str(exe), "bench", "--seeds", "0"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "roadside bench: error: --seeds 0 is not accepted; expected an integer >= 1"
