"""The command line's start-up: ``roadside --help`` against a bare ``python -c "import numpy"``,
timed in the same run, alternating, as whole processes (median of 5; smoke: 3). The target is
at most about twice the numpy import: the top-level help lists the sub-commands from a table
and imports none of them, so neither torch nor gymnasium loads (``tests/test_layers.py``
checks the modules)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _seconds(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def test_help_starts_about_as_fast_as_numpy(full, capsys):
    repeats = 5 if full else 3
    script = shutil.which("roadside") or str(Path(sys.executable).with_name("roadside"))
    ways = {"help": [script, "--help"], "numpy": [sys.executable, "-c", "import numpy"]}
    for command in ways.values():  # warm the file cache: the first start of either reads from disk
        _seconds(command)
    times: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(repeats):
        for name, command in ways.items():
            times[name].append(_seconds(command))
    med = {name: float(np.median(t)) for name, t in times.items()}
    ratio = med["help"] / med["numpy"]
    with capsys.disabled():
        print(f"\nstart-up, median of {repeats}: roadside --help {med['help'] * 1e3:.0f} ms, "
              f"python -c 'import numpy' {med['numpy'] * 1e3:.0f} ms ({ratio:.2f}x)")
    assert ratio <= 2.0, f"roadside --help takes {ratio:.2f}x a bare numpy import (target: at most 2x)"
