"""Speed of HighwayTraffic against highway-env's own env with the same traffic.

Both sides run the same road, the same ego ``Vehicle`` model and the same IDM traffic from the
same layout (``tests/highway_traffic_reference.py``: one stock ``IDMVehicle`` per vehicle of our
fleet), one 50 Hz simulation step per env step, and both draw a 96 × 96 frame: ours with
OpenCV (colour, with the car, the traffic and the indicator bar), highway-env's its pygame
``GrayscaleObservation`` (offscreen). They differ in how the traffic is stepped (ours:
``Fleet``, every vehicle in one numpy step; highway-env: an ``IDMVehicle`` object at a time,
with a search over every lane and every vehicle) and in how the frame is drawn.

``pytest bench/tests/test_bench_highway_traffic.py --benchmark`` measures properly and asserts
the ratio (≥ 5×) at the family's densest traffic (4 vehicles per 100 m of lane); without the
flag the ratio test skips and a tiny smoke run prints a rough ratio without asserting it.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, os.pardir, "tests"))

from highway_traffic_reference import reference_for  # noqa: E402
from roadside.envs.highway_traffic import HighwayTraffic  # noqa: E402

ROADS = ("straight", "left")
DENSITY = 4.0  # [vehicles / 100 m / lane]: the densest of the family's instances
MIN_RATIO = 5.0
OURS_ACTION = np.zeros(3, dtype=np.float32)  # no gas, no brake, straight wheels: the car keeps its speed
THEIRS_ACTION = np.zeros(2, dtype=np.float32)  # ContinuousAction (acceleration, steering): the same


def _benchmark_flag(config: pytest.Config) -> bool:
    try:
        return bool(config.getoption("--benchmark", default=False))
    except ValueError:
        return False


def _pair(road: str):
    """Ours, reset 55 m along the road (traffic behind the car as well; the bend of the left
    road begins at 60 m, so the 150 steps timed there cross into it with straight wheels and the
    car stays on the road), and the reference started from the same layout."""
    ours = HighwayTraffic(road, density=DENSITY)
    start = {"start_pose": (55.0, 0.0, -math.pi / 2) if road == "straight" else (40.0, 0.0, -math.pi / 2)}
    ours.reset(seed=5, options=start)
    return ours, reference_for(ours), start


def _time(env, action, steps: int) -> float:
    env.step(action)  # warm-up step
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return time.perf_counter() - t0


def _steps_per_second(road: str, steps: int, repeats: int) -> tuple[float, float, int]:
    """Steps/s of (ours, theirs) from the same layout, best of ``repeats``, interleaved so that
    both see the same machine load; a fresh pair each repeat (the same states are timed)."""
    best_ours = best_theirs = math.inf
    vehicles = 0
    for _ in range(repeats):
        ours, theirs, _ = _pair(road)
        vehicles = len(ours.fleet)
        best_ours = min(best_ours, _time(ours, OURS_ACTION, steps))
        best_theirs = min(best_theirs, _time(theirs, THEIRS_ACTION, steps))
        theirs.close()
    return steps / best_ours, steps / best_theirs, vehicles


@pytest.mark.parametrize("road", ROADS)
@pytest.mark.parametrize("which", ["roadside", "highway-env"])
def test_traffic_step_speed(benchmark, request, which, road):
    """pytest-benchmark timing of one step() of each env with the same traffic."""
    ours, theirs, _ = _pair(road)
    env, action = (ours, OURS_ACTION) if which == "roadside" else (theirs, THEIRS_ACTION)
    rounds = 200 if _benchmark_flag(request.config) else 10
    benchmark.pedantic(env.step, args=(action,), rounds=rounds, iterations=1, warmup_rounds=1)
    obs = env.step(action)[0]
    assert obs.dtype == np.uint8 and len(np.unique(obs)) >= 3, "a blank frame"
    theirs.close()


def _measure_and_print(road: str, steps: int, repeats: int) -> float:
    ours, theirs, vehicles = _steps_per_second(road, steps, repeats)
    ratio = ours / theirs
    print(f"\nHighwayTraffic({road!r}, {vehicles} IDM vehicles): {ours:.0f} steps/s; highway-env with the same "
          f"IDMVehicles and GrayscaleObservation 96x96: {theirs:.0f} steps/s; ratio {ratio:.1f}x "
          f"({steps} steps, best of {repeats})")
    return ratio


@pytest.mark.parametrize("road", ROADS)
def test_traffic_speed_ratio(request, capsys, road):
    """HighwayTraffic must step >= 5x faster than highway-env with the same traffic."""
    if not _benchmark_flag(request.config):
        pytest.skip("timing assertion runs only with --benchmark")
    with capsys.disabled():
        ratio = _measure_and_print(road, steps=150, repeats=7)
    assert ratio >= MIN_RATIO, f"HighwayTraffic is only {ratio:.1f}x faster (need {MIN_RATIO}x)"


@pytest.mark.parametrize("road", ROADS)
def test_traffic_speed_ratio_smoke(request, capsys, road):
    """Without --benchmark: a tiny run of the same measurement, printed, ratio not asserted."""
    if _benchmark_flag(request.config):
        pytest.skip("the full measurement runs in test_traffic_speed_ratio")
    with capsys.disabled():
        _measure_and_print(road, steps=20, repeats=1)
