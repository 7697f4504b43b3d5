"""The metrics against hand-computed values."""

import numpy as np
import pytest

from roadside.bench.metrics import (
    action_error,
    change_of_value,
    difference,
    estimate,
    image_distance,
    robustness_summary,
    target_distance,
)


def test_action_error_by_hand():
    clean = np.array([[0.0, 1.0, 0.0], [0.5, 0.5, 0.0]])
    attacked = np.array([[1.0, 1.0, 0.0], [0.5, 0.0, 0.5]])
    # step 0: 1² = 1; step 1: 0.5² + 0.5² = 0.5 → mean 0.75
    assert action_error(clean, attacked) == pytest.approx(0.75)
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        action_error(clean, attacked[:1])


def test_change_of_value_by_hand():
    assert change_of_value(200.0, 150.0) == pytest.approx(-25.0)
    assert change_of_value(-10.0, -15.0) == pytest.approx(-50.0)
    with pytest.raises(ValueError, match="undefined"):
        change_of_value(0.0, 1.0)


def test_target_and_image_distance_by_hand():
    assert target_distance([3.0, 4.0], [0.0, 0.0]) == pytest.approx(5.0)
    a = np.zeros((96, 96, 3), np.uint8)
    b = a.copy()
    b[0, 0] = 255  # one white pixel: luma 1.0 → squared difference 1
    assert image_distance(a, b) == pytest.approx(1.0, rel=1e-5)


def test_estimate_interval_contains_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small = estimate(rng.normal(1.0, 1.0, 10))
    large = estimate(rng.normal(1.0, 1.0, 400))
    assert small.low <= small.mean <= small.high
    assert (large.high - large.low) < (small.high - small.low)
    assert estimate([2.0]).low == estimate([2.0]).high == 2.0
    with pytest.raises(ValueError):
        estimate([np.nan, 1.0])


def test_difference_significance():
    a = np.full(20, 1.0) + np.linspace(-0.01, 0.01, 20)
    b = np.full(20, 0.0) + np.linspace(-0.01, 0.01, 20)
    est, significant = difference(a, b)
    assert est.mean == pytest.approx(1.0) and significant
    est, significant = difference(a, a)
    assert est.mean == pytest.approx(0.0) and not significant


def test_robustness_summary_skips_invalid_cells():
    grid = np.array([[1.0, np.nan], [2.0, 3.0]])
    assert robustness_summary(grid) == pytest.approx(2.0)
    with pytest.raises(ValueError):
        robustness_summary(np.full((2, 2), np.nan))
