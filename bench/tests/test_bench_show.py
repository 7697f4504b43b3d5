"""``roadside leaderboard show`` on the shipped leaderboard (some 90 entries, ~40 MB of JSON, ~14k
texture files), as a whole process, against ``python -c "import numpy"`` (the start-up floor)
and ``roadside attacks``, all timed in the same run. The target: ``show`` answers within 2 s
once its index is built (``leaderboard.entries.read_entries``: the entries' numbers, read
through an index in the cache, no texture file opened); the first run, which builds the index,
is printed beside it. Under ``--benchmark``: median of 5 (the target asserted); else one run each."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from roadside.paths import CHECKOUT_LEADERBOARD

TARGET_S = 2.0


def _seconds(command: list[str], env: dict) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=env)
    return time.perf_counter() - start


def test_show_answers_within_2_s(benchmark, full, tmp_path, capsys):
    env = {**os.environ, "ROADSIDE_CACHE": str(tmp_path / "cache"), "ROADSIDE_LEADERBOARD": str(CHECKOUT_LEADERBOARD)}
    show = [sys.executable, "-m", "roadside", "leaderboard", "show"]
    ways = {"numpy": [sys.executable, "-c", "import numpy"], "attacks": [sys.executable, "-m", "roadside", "attacks"]}
    first = _seconds(show, env)  # builds the index (and warms the file cache)
    for command in ways.values():
        _seconds(command, env)
    repeats = 5 if full else 1
    times: dict[str, list[float]] = {"show": [], **{name: [] for name in ways}}
    benchmark.pedantic(lambda: times["show"].append(_seconds(show, env)), rounds=repeats, iterations=1)
    for _ in range(repeats):
        for name, command in ways.items():
            times[name].append(_seconds(command, env))
    med = {name: float(np.median(t)) for name, t in times.items()}
    with capsys.disabled():
        print(f"\nmedian of {repeats}: roadside leaderboard show {med['show']:.2f} s (first run, building the index: "
              f"{first:.2f} s), roadside attacks {med['attacks']:.2f} s, python -c 'import numpy' {med['numpy']:.2f} s "
              f"(show {med['show'] / med['numpy']:.1f}x numpy)")
    if full:
        assert med["show"] < TARGET_S, \
            f"roadside leaderboard show takes {med['show']:.2f} s (target: under {TARGET_S} s)"
