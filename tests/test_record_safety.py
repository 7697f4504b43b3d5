"""Recording never loses data: an entry file that does not read stops the recording before
anything is written (the file and every texture stay as they are), two recordings into one
folder at once keep both, and Ctrl-C during ``roadside bench`` ends with one line saying what
the cache kept and how to resume, not a traceback."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from roadside.attacks import get_attack
from roadside.bench.grid import Cell
from roadside.leaderboard.entries import EntryUnreadable, read_entries
from roadside.leaderboard.record import record, unrecorded

from test_leaderboard import fake_result


def cell(scenario: str) -> Cell:
    return Cell(scenario, "carracing-ppo-bc", "targeted", (("epsilon", 0.9),), (0, 1), None, 10)


def result(c: Cell, td: float):
    """A valid result of ``c``, with the attack's parameters as it ran (the id ``unrecorded`` expects)."""
    return dataclasses.replace(fake_result(c, td), params=dict(get_attack(c.attack, **dict(c.params)).params))


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder``, by relative path, with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def recorded(tmp_path) -> Path:
    """An entry of two scenarios, with their textures: the entry file's path."""
    [path] = record({cell("left"): result(cell("left"), 5.0), cell("straight"): result(cell("straight"), 6.0)}, tmp_path)
    assert len(list((tmp_path / path.stem).glob("*.npy"))) == 2
    return path


def conflicted(text: str) -> str:
    """The entry as ``git merge`` leaves it when both sides changed the same lines."""
    lines = text.splitlines(keepends=True)
    return "".join([*lines[:3], "<<<<<<< HEAD\n", *lines[3:6], "=======\n", *lines[3:6],
                    ">>>>>>> other-machine\n", *lines[6:]])


def test_an_entry_with_merge_conflict_markers_stops_the_recording_and_nothing_is_touched(recorded):
    folder = recorded.parent
    recorded.write_text(conflicted(recorded.read_text()))
    before = snapshot(folder)
    with pytest.raises(EntryUnreadable) as caught:
        record({cell("right"): result(cell("right"), 7.0)}, folder)
    message = str(caught.value)
    assert "\n" not in message and str(recorded) in message
    assert f"resolve the merge conflict in {recorded} (keep both sides' scenarios), then run again" in message
    assert snapshot(folder) == before  # the entry and both textures, byte for byte; no texture of 'right'
    with pytest.raises(EntryUnreadable, match="merge conflict"):  # --missing would run the entry's scenarios again
        unrecorded([cell("left"), cell("right")], folder)


@pytest.mark.parametrize("damage", ["truncated", "not an entry"])
def test_a_damaged_entry_file_stops_the_recording_and_nothing_is_touched(recorded, damage):
    folder = recorded.parent
    text = recorded.read_text()
    recorded.write_text(text[: len(text) // 2] if damage == "truncated" else text.replace('"scenarios"', '"scenes"'))
    before = snapshot(folder)
    with pytest.raises(EntryUnreadable) as caught:
        record({cell("left"): result(cell("left"), 5.0)}, folder, replace=True)
    message = str(caught.value)
    assert "\n" not in message and str(recorded) in message
    assert f"restore it from git (`git checkout -- {recorded}`) or delete it to record afresh" in message
    assert snapshot(folder) == before
    _, skipped = read_entries(folder)  # the tables skip it, and say the same
    assert [s.path for s in skipped] == [recorded] and "git checkout" in skipped[0].reason


INSTANCES = [f"carracing-test-{i:03d}" for i in range(24)]


def suite_result(name: str):
    """A valid result of one ``carracing-test`` instance (a suite entry's metrics too)."""
    c = Cell(name, "carracing-ppo-bc", "targeted", (), (0, 1), None, 30)
    res = fake_result(c, 5.0)
    return c, dataclasses.replace(res, params=dict(get_attack("targeted").params),
                                  per_seed={**res.per_seed, "hijack_score": [0.0, 0.0], "off_road": [0.0, 0.0]})


def record_one_by_one(names: list[str], folder: str, start) -> None:
    """A recording per instance, as a long run's batches finish: many read-merge-writes of one entry."""
    start.wait()
    for name in names:
        record(dict([suite_result(name)]), Path(folder))


def test_two_recordings_into_one_folder_at_once_keep_both(tmp_path):
    """Two ``--instances`` halves of one suite entry recorded side by side: every instance of
    both, and every texture, is in the entry."""
    ctx = multiprocessing.get_context("spawn")
    start = ctx.Barrier(2)
    halves = [INSTANCES[0::2], INSTANCES[1::2]]
    workers = [ctx.Process(target=record_one_by_one, args=(half, str(tmp_path), start)) for half in halves]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=240)
    assert [w.exitcode for w in workers] == [0, 0]
    [entry], skipped = read_entries(tmp_path)  # read_entries checks every listed texture's file and sha256
    assert not skipped
    assert sorted(entry["scenarios"]) == INSTANCES
    listed = {t["file"] for sc in entry["scenarios"].values() for t in sc["textures"]}
    assert len(listed) == len(INSTANCES)
    assert {str(p.relative_to(tmp_path)) for p in (tmp_path / entry["id"]).glob("*.npy")} == listed


def test_ctrl_c_during_bench_says_what_is_kept_and_how_to_resume(tmp_path):
    """SIGINT to the run's process group (a terminal's Ctrl-C) while a cell is fitting."""
    args = ["bench", "--scenarios", "left", "--attacks", "targeted", "--victims", "carracing-ppo-bc",
            "--iterations", "100000", "--seeds", "1", "--no-record", "--leaderboard", str(tmp_path / "board")]
    env = {**os.environ, "ROADSIDE_CACHE": str(tmp_path / "cache"), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "roadside", *args], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 180
        while "benchmark cells" not in "".join(err):  # the grid has started: its progress bar is drawn
            assert proc.poll() is None, "".join(err)
            assert time.monotonic() < deadline, "roadside bench did not start its grid"
            time.sleep(0.1)
        time.sleep(1.0)  # inside the fit
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=120) == 130
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    reader.join(timeout=10)
    text = "".join(err)
    assert "Traceback" not in text, text
    said = [line for line in text.splitlines() if "resume" in line]
    assert len(said) == 1 and text.splitlines()[-1] == said[0], text
    assert said[0].startswith("roadside bench: interrupted; 0 of its 1 cells are finished and kept in the cell cache")
    assert str(tmp_path / "cache") in said[0] and said[0].endswith(shlex.join(args))
