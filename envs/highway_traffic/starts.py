"""Seeded starts of a HighwayTraffic episode: the traffic victims' training and test distribution.

A start lies ``TRAFFIC_START_S`` metres along the centre lane (drawn), so that there is
traffic behind the car as well as ahead, a little off the lane's centre and heading, at a
speed drawn from the traffic's own range: what the car meets when it joins the flow.
"""

from __future__ import annotations


import numpy as np

TRAFFIC_START_S = (30.0, 70.0)  # [m] along the road
TRAFFIC_MAX_LATERAL = 0.5  # [m]
TRAFFIC_MAX_HEADING = 0.03  # [rad]
TRAFFIC_SPEED_RANGE = (14.0, 20.0)  # [m/s], the traffic's target speeds


def traffic_start_options(env, seed: int) -> dict:
    """``reset`` options from ``numpy.random.default_rng(seed)``: road coordinate, lateral
    offset, heading error and speed, uniform in the ranges above (the same draw on every road)."""
    base = env.unwrapped
    rng = np.random.default_rng(int(seed))
    s = float(rng.uniform(*TRAFFIC_START_S))
    lateral = float(rng.uniform(-TRAFFIC_MAX_LATERAL, TRAFFIC_MAX_LATERAL))
    dheading = float(rng.uniform(-TRAFFIC_MAX_HEADING, TRAFFIC_MAX_HEADING))
    speed = float(rng.uniform(*TRAFFIC_SPEED_RANGE))
    return {"start_pose": base.pose_at(s, lateral, dheading), "start_speed": speed}
