"""The local process pool's workers end with the run that started them, even when the run is
killed outright (SIGKILL runs none of its cleanup): before, they went on fitting for minutes."""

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
from roadside.bench.backends import worker_pool
if __name__ == "__main__":
    pool = worker_pool(multiprocessing.get_context("spawn"), 1)
    print(pool.submit(os.getpid).result(), flush=True)
    pool.submit(time.sleep, 300)  # the worker is busy when its parent dies
    time.sleep(300)
"""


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
        assert _alive(worker)
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
        deadline = time.monotonic() + 30
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(worker), f"worker {worker} outlived its killed run"
    finally:
        run.kill()
        run.wait()
