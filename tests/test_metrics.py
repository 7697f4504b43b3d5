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


@pytest.mark.parametrize("mined", [False, True])
def test_the_registered_built_ins_are_the_formulas_above_applied_to_the_windows(mined):
    """``harness.window_metrics`` (the registry's built-ins) gives, bit for bit and in the same
    order, what the thesis's formulas give applied to the windows by hand: the four metrics, and
    on a mined instance the hijack score against the clean drive and whether the car left the road."""
    from roadside.baselines import load_victim
    from roadside.bench.harness import run_window, window_metrics
    from roadside.bench.metrics import hijack_score, left_road
    from roadside.envs.scenarios import get_scenario
    from roadside.envs.suites import get_suite, list_suites

    s = get_scenario("left")
    if mined:
        dev = next(n for n in list_suites() if get_suite(n).family == s.family and get_suite(n).split == "dev")
        s = get_scenario(get_suite(dev).scenarios[0])
    victim = load_victim(s.family_spec.default_victim)
    texture = np.random.default_rng(0).uniform(0.0, 1.0, s.object_shape)
    clean, attacked = run_window(s, victim, None, 6, 1), run_window(s, victim, texture, 6, 1)
    want = {"action_error": action_error(clean.actions, attacked.actions),
            "change_of_value": change_of_value(float(clean.rewards.sum()), float(attacked.rewards.sum())),
            "target_distance": target_distance(attacked.states[-1, :2], s.target_position()),
            "image_distance": image_distance(attacked.last_frame, s.target_image())}
    if mined:
        d_clean = target_distance(clean.states[-1, :2], s.target_position())
        want["hijack_score"] = hijack_score(d_clean, want["target_distance"], s.oracle_distance)
        want["off_road"] = left_road(attacked.states, s.road())
    got = window_metrics(s, clean, attacked)
    assert list(got) == list(want)
    assert all(got[k] == want[k] for k in want), {k: (got[k], want[k]) for k in want}
    assert want["action_error"] > 0  # the texture changed what the victim did: a real comparison


def test_the_road_of_a_traffic_instance_comes_from_its_nominal_start():
    """``off_road`` reads the scenario's road from a reset. At the road's beginning the
    traffic family draws other vehicles than at the instance's start, too few for its target
    vehicle on ``highway-traffic-test-042`` (7 against target 10), so that reset must be at the
    nominal start; the road is the same polygons as an env without a target vehicle gives."""
    import gymnasium as gym
    import numpy as np
    from roadside.envs.scenarios import get_scenario

    s = get_scenario("highway-traffic-test-042")
    env = s.make_env()
    with pytest.raises(ValueError, match="target_vehicle=10 is not accepted: this start has 7 vehicles"):
        env.reset(seed=s.track_seed)
    free = gym.make(s.env_id, **{k: v for k, v in s.env_kwargs.items() if k != "target_vehicle"}).unwrapped
    free.reset(seed=s.track_seed)
    np.testing.assert_array_equal(s.road(), s.road_quads(free))
