"""The traffic victims' teacher: it drives dense traffic on every road without a crash, and its
``headway`` and ``jam_gap`` set the distance it keeps (the margin a pixel student is taught)."""

from __future__ import annotations

import math

import pytest

from roadside.envs.highway_traffic import HighwayTraffic
from roadside.envs.highway_traffic.driver import HEADWAY, JAM_GAP, TrafficExpert
from roadside.envs.highway_traffic.starts import traffic_start_options


def _drive(road: str, seed: int, expert: TrafficExpert, steps: int = 500):
    """``(crashed, off_road, smallest gap ahead over the drive [m])``."""
    env = HighwayTraffic(road, density=4.0)
    env.reset(seed=seed, options=traffic_start_options(env, seed))
    expert.reset()
    least = math.inf
    info = {}
    for _ in range(steps):
        _, _, terminated, _, info = env.step(expert.act(env))
        least = min(least, env.lane_neighbours()[0])
        if terminated:
            break
    return bool(info["crashed"]), bool(info["off_road"]), least


@pytest.mark.parametrize("road", ["straight", "left", "right"])
def test_the_expert_drives_dense_traffic_without_a_crash(road):
    for seed in (3, 4):
        crashed, off_road, least = _drive(road, seed, TrafficExpert(target_speed=18.0))
        assert not crashed and not off_road, (road, seed)
        assert least < 40.0, "no vehicle came near: the drive tests no following"


def test_a_longer_headway_keeps_a_larger_gap():
    """The same start: the 2 s + 8 m teacher's least gap exceeds the default's, and neither
    comes closer than its jam gap allows at the speeds reached."""
    default = _drive("straight", 3, TrafficExpert(target_speed=18.0))[2]
    wider = _drive("straight", 3, TrafficExpert(target_speed=18.0, headway=2.0, jam_gap=8.0))[2]
    assert default > 0.5 * JAM_GAP
    assert wider > default + 1.0, (wider, default)


def test_the_spacing_is_validated_and_defaults_to_the_warm_up_drivers():
    expert = TrafficExpert()
    assert (expert.headway, expert.jam_gap) == (HEADWAY, JAM_GAP)
    with pytest.raises(ValueError, match="unknown HighwayExpert parameter"):
        TrafficExpert(headaway=2.0)
    for bad in ({"headway": 0.0}, {"headway": float("nan")}, {"jam_gap": -1.0}):
        with pytest.raises(ValueError, match="expected headway > 0"):
            TrafficExpert(**bad)
