"""Seeded starts of a HighwayRoad episode: the victims' test distribution (and training's),
and the harder starts of the stress test.

Every road is tested from a start drawn from each test seed: a few metres along the centre
lane, off its centre and heading a little off the road, at a speed drawn from a range. The
stress test (``highway_stress_start_options``) starts further off the centre, at a larger
angle and faster, on tight two-lane bends (``roadside.envs.families``): there the shipped
victims differ, where on the thesis-style roads every one of them finishes every episode.
"""

from __future__ import annotations

import math

import numpy as np

HIGHWAY_ROADS = ("straight", "left", "right")
HIGHWAY_START_S = 5.0  # [m] along the road, as the env's default start
HIGHWAY_MAX_LATERAL = 1.0  # [m] |offset| from the centre-lane centre (the car stays in the lane)
HIGHWAY_MAX_HEADING = 0.05  # [rad] |heading error| relative to the road
HIGHWAY_SPEED_RANGE = (10.0, 25.0)  # [m/s] start speed
STRESS_MAX_LATERAL = 2.5  # [m] on a two-lane road (half-width 4 m) the car starts up to 1.5 m from the edge
STRESS_MAX_HEADING = 0.25  # [rad]
STRESS_SPEED_RANGE = (25.0, 35.0)  # [m/s]
STRESS_ROAD = {"lanes": 2, "radius": 25.0, "straight_in": 40.0}  # a tight quarter-circle bend soon after the start


def _options(env, seed: int, max_lateral: float, max_heading: float, speed_range) -> dict:
    base = env.unwrapped
    rng = np.random.default_rng(int(seed))
    lateral = float(rng.uniform(-max_lateral, max_lateral))
    dheading = float(rng.uniform(-max_heading, max_heading))
    speed = float(rng.uniform(*speed_range))
    lane = base.centre[0]
    x, y = lane.position(HIGHWAY_START_S, lateral)
    angle = float(lane.heading_at(HIGHWAY_START_S)) + dheading - math.pi / 2
    return {"start_pose": (float(x), float(y), angle), "start_speed": speed}


def highway_stress_start_options(env, seed: int) -> dict:
    """The stress test's start: as ``highway_start_options`` with the ``STRESS_*`` ranges."""
    return _options(env, seed, STRESS_MAX_LATERAL, STRESS_MAX_HEADING, STRESS_SPEED_RANGE)


def highway_start_options(env, seed: int) -> dict:
    """The ``reset`` options of a HighwayRoad episode with seed ``seed``: a start
    ``HIGHWAY_START_S`` m along the centre lane, lateral offset, heading error and speed drawn
    uniformly from ``numpy.random.default_rng(seed)`` (the same draw on every road)."""
    return _options(env, seed, HIGHWAY_MAX_LATERAL, HIGHWAY_MAX_HEADING, HIGHWAY_SPEED_RANGE)
