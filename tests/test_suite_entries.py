"""``scripts/suite_entries.py`` names the command behind every shipped test-suite entry: each
command must select exactly the configuration of an entry in ``leaderboard/entries`` (the
entry id is recomputed from the cells it selects), and every full test-suite entry must have
its command listed, so the docs' tables can be re-run by anyone."""

import importlib.util
import sys
from pathlib import Path

import pytest
from roadside.leaderboard.entries import read_entries

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("suite_entries", ROOT / "scripts" / "suite_entries.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def cells(script):
    return {run.name: script.selected_cells(run) for run in script.RUNS}


@pytest.fixture(scope="module")
def ids(script, cells):
    return {run.name: script.entry_ids(run, cells[run.name]) for run in script.RUNS}


@pytest.fixture(scope="module")
def entries():
    found, skipped = read_entries()
    assert not skipped
    return {e["id"]: e for e in found}


def test_each_command_selects_one_entry_that_is_complete_exactly_where_marked_shipped(script, cells, ids, entries):
    """``shipped`` is what the entries hold: a shipped run's entry holds every instance its
    command selects; a run not marked shipped is not run yet or partial (a subset grown so far)."""
    for run in script.RUNS:
        assert len(ids[run.name]) == 1, (run.name, ids[run.name])
        (eid,) = ids[run.name]
        wanted = {c.scenario for c in cells[run.name]}
        held = wanted & set(entries[eid]["scenarios"]) if eid in entries else set()
        if run.shipped:
            assert held == wanted, (run.name, eid, f"holds {len(held)} of the {len(wanted)} selected instances")
        else:
            assert held != wanted, (run.name, eid, "holds every selected instance: mark it shipped")
            assert run.estimate, (run.name, "a run not yet complete states its estimated wall time")


def test_every_full_test_suite_entry_has_its_command_listed(ids, entries):
    listed = set().union(*ids.values())
    full = {eid for eid, e in entries.items()
            if e.get("suite", "").endswith("-test") and len(e["scenarios"]) == 150}
    assert len(full) >= 10
    assert full <= listed, sorted(full - listed)


def test_an_unknown_run_names_the_known_ones(script, capsys):
    with pytest.raises(KeyError, match="carracing-test/targeted@200"):
        script.by_name("carracing-test/nope")
    assert script.main(["carracing-test/nope"]) == 2
    assert "known:" in capsys.readouterr().err
