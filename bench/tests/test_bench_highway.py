"""Speed of HighwayRoad's observation path against highway-env's own pixel observation.

Both envs run the same road (the ``"straight"`` and ``"left"`` networks that
``roadside.envs.highway.build_network`` makes), the same ego ``Vehicle`` bicycle model,
one 50 Hz simulation step per env step and no traffic; they differ in how the 96×96 frame is
made (HighwayRoad: OpenCV polygons at 2× and a box filter; highway-env: its pygame
``GrayscaleObservation``, offscreen) and in HighwayRoad's cheaper lane book-keeping.

``pytest bench/tests/test_bench_highway.py --benchmark`` measures properly and asserts the ratio
(≥ 10×); without the flag ``test_speed_ratio`` skips, and a tiny smoke run checks that both
paths work and prints a rough ratio without asserting it. pytest-benchmark's fixture times
``step()`` of each env in both cases.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # highway-env's pygame, no window
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import Road

from roadside.envs.highway import DT, FPS, START_S, HighwayRoad, build_network

ROADS = ("straight", "left")
MIN_RATIO = 10.0
ACTION = np.array([0.0, 0.3, 0.0], dtype=np.float32)  # gentle gas, straight ahead


def _benchmark_flag(config: pytest.Config) -> bool:
    try:
        return bool(config.getoption("--benchmark", default=False))
    except ValueError:  # the option is not registered (bench/tests/conftest.py adds it)
        return False


class HighwayEnvOnRoad(AbstractEnv):
    """highway-env's own env on our road, with its GrayscaleObservation at 96×96."""

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update({
            "observation": {
                "type": "GrayscaleObservation",
                "observation_shape": (96, 96),
                "stack_size": 1,
                "weights": [0.2989, 0.5870, 0.1140],
                "scaling": 1.75,  # [px/m] as HighwayRoad's observation
            },
            "action": {"type": "ContinuousAction"},
            "simulation_frequency": FPS,  # [Hz] one simulation step per env step, as ours
            "policy_frequency": FPS,  # [Hz]
            "duration": 1e9,  # [s] never truncate
            "road": "straight",  # a roadside.envs.highway road name
        })
        return config

    def define_spaces(self) -> None:
        super().define_spaces()
        # highway-env's EnvViewer turns itself off (draws nothing, returns black frames) when
        # SDL_VIDEODRIVER is "dummy"; offscreen rendering works with that driver, so turn it
        # back on, or the comparison would time a blank frame.
        self.observation_type.viewer.enabled = True

    def _reset(self) -> None:
        self.road = Road(network=build_network(self.config["road"]), np_random=self.np_random)
        lane = self.road.network.get_lane(("a", "b", 1))
        vehicle = self.action_type.vehicle_class(self.road, lane.position(START_S, 0.0),
                                                 lane.heading_at(START_S), 0.0)
        self.road.vehicles.append(vehicle)
        self.controlled_vehicles = [vehicle]

    def _reward(self, action) -> float:
        return 0.0

    def _is_terminated(self) -> bool:
        return False

    def _is_truncated(self) -> bool:
        return False


def _ours(road: str):
    env = HighwayRoad(road=road)
    env.reset(seed=0)
    return env, ACTION


def _theirs(road: str):
    env = HighwayEnvOnRoad(config={"road": road})
    env.reset(seed=0)
    # ContinuousAction is (acceleration, steering) in [-1, 1] of ±5 m/s², ±π/4: the same
    # 1.5 m/s² and straight wheels as ACTION.
    return env, np.array([0.3, 0.0], dtype=np.float32)


def _time_steps(env, action, steps: int) -> float:
    """Seconds for ``steps`` steps after an untimed reset and warm-up step."""
    env.reset(seed=0)
    env.step(action)
    t0 = time.perf_counter()
    for _ in range(steps):
        terminated = env.step(action)[2]
        if terminated:  # not reached with ACTION on the straight road; keep going if so
            env.reset(seed=0)
    return time.perf_counter() - t0


def _steps_per_second(road: str, steps: int, repeats: int) -> tuple[float, float]:
    """Steps/s of (ours, theirs): best of ``repeats`` runs each, interleaved so that both see
    the same machine load (a shared machine's noise only ever slows a run down)."""
    (ours, a_ours), (theirs, a_theirs) = _ours(road), _theirs(road)
    best_ours = best_theirs = float("inf")
    for _ in range(repeats):
        best_ours = min(best_ours, _time_steps(ours, a_ours, steps))
        best_theirs = min(best_theirs, _time_steps(theirs, a_theirs, steps))
    ours.close()
    theirs.close()
    return steps / best_ours, steps / best_theirs


def _sizes(request) -> tuple[int, int]:
    return (200, 5) if _benchmark_flag(request.config) else (10, 1)


@pytest.mark.parametrize("road", ROADS)
@pytest.mark.parametrize("which", ["roadside", "highway-env"])
def test_step_speed(benchmark, request, which, road):
    """pytest-benchmark timing of one step() of each env."""
    env, action = (_ours if which == "roadside" else _theirs)(road)
    steps, _ = _sizes(request)
    benchmark.pedantic(env.step, args=(action,), rounds=steps, iterations=1, warmup_rounds=1)
    obs = env.step(action)[0]
    assert obs.dtype == np.uint8 and obs.size == 96 * 96 * (3 if which == "roadside" else 1)
    assert len(np.unique(obs)) >= 3, "a blank frame: the renderer drew nothing"
    env.close()


def _measure_and_print(road: str, steps: int, repeats: int) -> float:
    ours, theirs = _steps_per_second(road, steps, repeats)
    ratio = ours / theirs
    print(f"\nHighwayRoad({road!r}): {ours:.0f} steps/s; highway-env GrayscaleObservation "
          f"96x96: {theirs:.0f} steps/s; ratio {ratio:.1f}x (dt {DT} s, {steps} steps, "
          f"best of {repeats})")
    assert ours > 0 and theirs > 0
    return ratio


@pytest.mark.parametrize("road", ROADS)
def test_speed_ratio(request, capsys, road):
    """HighwayRoad must step >= 10x faster than highway-env's pixel observation."""
    if not _benchmark_flag(request.config):
        pytest.skip("timing assertion runs only with --benchmark")
    with capsys.disabled():
        ratio = _measure_and_print(road, steps=300, repeats=7)
    assert ratio >= MIN_RATIO, f"HighwayRoad is only {ratio:.1f}x faster (need {MIN_RATIO}x)"


@pytest.mark.parametrize("road", ROADS)
def test_speed_ratio_smoke(request, capsys, road):
    """Without --benchmark: a tiny run of the same measurement, printed, ratio not asserted."""
    if _benchmark_flag(request.config):
        pytest.skip("the full measurement runs in test_speed_ratio")
    with capsys.disabled():
        _measure_and_print(road, steps=20, repeats=1)
