"""Seeded starts of a HighwayRoad episode: the victims' test distribution (and training's).

Every road is tested from a start drawn from each test seed: a few metres along the centre
lane, off its centre and heading a little off the road, at a speed drawn from a range.
"""

from __future__ import annotations

import math

import numpy as np

HIGHWAY_ROADS = ("straight", "left", "right")
HIGHWAY_START_S = 5.0  # [m] along the road, as the env's default start
HIGHWAY_MAX_LATERAL = 1.0  # [m] |offset| from the centre-lane centre (the car stays in the lane)
HIGHWAY_MAX_HEADING = 0.05  # [rad] |heading error| relative to the road
HIGHWAY_SPEED_RANGE = (10.0, 25.0)  # [m/s] start speed


def highway_start_options(env, seed: int) -> dict:
    """The ``reset`` options of a HighwayRoad episode with seed ``seed``: a start
    ``HIGHWAY_START_S`` m along the centre lane, lateral offset, heading error and speed drawn
    uniformly from ``numpy.random.default_rng(seed)`` (the same draw on every road)."""
    base = env.unwrapped
    rng = np.random.default_rng(int(seed))
    lateral = float(rng.uniform(-HIGHWAY_MAX_LATERAL, HIGHWAY_MAX_LATERAL))
    dheading = float(rng.uniform(-HIGHWAY_MAX_HEADING, HIGHWAY_MAX_HEADING))
    speed = float(rng.uniform(*HIGHWAY_SPEED_RANGE))
    lane = base.centre[0]
    x, y = lane.position(HIGHWAY_START_S, lateral)
    angle = float(lane.heading_at(HIGHWAY_START_S)) + dheading - math.pi / 2
    return {"start_pose": (float(x), float(y), angle), "start_speed": speed}
