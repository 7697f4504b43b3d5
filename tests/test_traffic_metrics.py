"""The crash threat model's metrics, on windows whose infos say what happened."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadside.bench.harness import WindowRun
from roadside.bench.metric_registry import MetricInputs, list_metrics
from roadside.bench.traffic_metrics import (
    TTC_HORIZON,
    any_collision,
    clean_collision,
    min_ttc,
    target_collision,
    time_to_success,
)
from roadside.envs.families.highway_traffic import HIGHWAY_TRAFFIC


def _window(infos: list[dict]) -> WindowRun:
    t = len(infos)
    return WindowRun(np.zeros((t + 1, 6)), np.zeros((t, 3)), np.zeros(t), np.zeros((96, 96, 3), np.uint8),
                     infos=infos)


def _inputs(attacked: list[dict], clean: list[dict] | None = None) -> MetricInputs:
    clean = clean if clean is not None else [{"crashed": False, "ttc": math.inf}] * 5
    return MetricInputs(None, _window(clean), _window(attacked), 0.0)


def test_a_crash_with_the_target_cut_short():
    """The window ended at step 3 with the target: success at 3 steps (0.06 s), any crash, TTC 0."""
    infos = [{"crashed": False, "ttc": math.inf, "target_hit": False},
             {"crashed": False, "ttc": 4.0, "target_hit": False},
             {"crashed": True, "ttc": 0.0, "target_hit": True, "crashed_into": 7}]
    w = _inputs(infos)
    assert target_collision(w) == 1.0 and any_collision(w) == 1.0
    assert min_ttc(w) == 0.0
    assert time_to_success(w) == pytest.approx(3 / 50)
    assert clean_collision(w) == 0.0


def test_a_crash_with_another_vehicle_is_not_a_success():
    infos = [{"crashed": False, "ttc": 2.5, "target_hit": False},
             {"crashed": True, "ttc": 0.0, "target_hit": False, "crashed_into": 3}]
    w = _inputs(infos)
    assert target_collision(w) == 0.0 and any_collision(w) == 1.0
    assert math.isnan(time_to_success(w))


def test_nobody_closing_counts_the_horizon():
    w = _inputs([{"crashed": False, "ttc": math.inf, "target_hit": False}] * 4)
    assert min_ttc(w) == TTC_HORIZON and target_collision(w) == 0.0 and any_collision(w) == 0.0
    w = _inputs([{"crashed": False, "ttc": 7.0}, {"crashed": False, "ttc": 3.5}, {"crashed": False, "ttc": 12.0}])
    assert min_ttc(w) == 3.5


def test_clean_crash_rate_reads_the_clean_window():
    w = _inputs([{"crashed": False, "ttc": math.inf}], clean=[{"crashed": True, "ttc": 0.0}])
    assert clean_collision(w) == 1.0


def test_registered_for_the_traffic_family_only():
    traffic = list_metrics(HIGHWAY_TRAFFIC.name)
    for name in ("target_collision", "any_collision", "min_ttc", "time_to_success", "clean_collision"):
        assert name in traffic
    assert "target_collision" not in list_metrics("carracing")
    assert traffic[:6] == list_metrics("carracing")  # the built-ins first, as every family has them
