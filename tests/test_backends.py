"""The processes a local run starts (its pool workers, the progress queue's manager, and the
resource tracker they share) end with it, even when the run is killed outright (SIGKILL runs none
of its cleanup): before, the workers went on fitting for minutes and the manager idled on."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPT = """
import multiprocessing, os, time
from roadside.bench.backends import progress_manager, worker_pool
if __name__ == "__main__":
    ctx = multiprocessing.get_context("spawn")
    queue = progress_manager(ctx).Queue()
    pool = worker_pool(ctx, 1)
    print(pool.submit(os.getpid).result(), flush=True)
    pool.submit(time.sleep, 300)  # the worker is busy when its parent dies
    time.sleep(300)
"""


def _children(pid: int) -> set[int]:
    """The running processes whose parent is ``pid``."""
    found = set()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:  # ended while listed
            continue
        if f"\nPPid:\t{pid}\n" in text and _alive(int(status.parent.name)):
            found.add(int(status.parent.name))
    return found


def _alive(pid: int) -> bool:
    """Running (a zombie that nobody has reaped yet has ended)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in state and "\nState:\tX" not in state


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")
def test_a_killed_runs_workers_end_with_it(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    run = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(run.stdout.readline())
        started = _children(run.pid)
        assert worker in started and len(started) >= 3, started  # the worker, the manager, the resource tracker
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
        deadline = time.monotonic() + 30
        while any(map(_alive, started)) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = sorted(pid for pid in started if _alive(pid))
        assert not left, f"processes {left} (the worker: {worker}) outlived their killed run"
    finally:
        run.kill()
        run.wait()
