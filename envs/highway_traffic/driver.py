"""A privileged driver for ``roadside/HighwayTraffic-v0``: keeps its lane and its distance.

It lives in the envs layer because the family's scenarios drive their warm-up with it
(``Family.warmup_driver``); ``roadside.baselines.traffic_expert`` re-exports it for the victims.

Steering is :class:`HighwayExpert`'s pure pursuit on the centre line (the centre lane of the
three-lane roads); speed is the Intelligent Driver Model on the vehicle ahead in the car's
lane (``env.lane_neighbours()``, simulator state, never pixels), with highway-env's IDM
constants, turned into gas or brake: ``gas = a / MAX_ACCELERATION`` for a > 0, ``brake =
−a / MAX_BRAKING`` otherwise. The gap is bumper to bumper, so the jam distance is the 5 m
highway-env adds to a car length.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from roadside.envs.highway.driver import HighwayExpert
from roadside.envs.highway import MAX_ACCELERATION, MAX_BRAKING

JAM_GAP = IDMVehicle.DISTANCE_WANTED - IDMVehicle.LENGTH  # [m] bumper to bumper


class TrafficExpert(HighwayExpert):
    """Pure pursuit on the centre line and IDM on the lane's vehicle ahead."""

    def act(self, env: gym.Env) -> np.ndarray:
        steer, _, _ = super().act(env)
        base = env.unwrapped
        speed = float(base.vehicle.speed)
        gap, v_front, _, _ = base.lane_neighbours()
        a_max, b = IDMVehicle.COMFORT_ACC_MAX, -IDMVehicle.COMFORT_ACC_MIN
        acc = a_max * (1.0 - (max(speed, 0.0) / max(self.target_speed, 1e-2)) ** IDMVehicle.DELTA)
        if math.isfinite(gap):
            wanted = JAM_GAP + speed * IDMVehicle.TIME_WANTED + speed * (speed - v_front) / (2 * math.sqrt(a_max * b))
            acc -= a_max * (max(wanted, 0.0) / max(gap, 1e-2)) ** 2
        gas = min(max(acc / MAX_ACCELERATION, 0.0), 1.0)
        brake = min(max(-acc / MAX_BRAKING, 0.0), 1.0)
        return np.array([steer, gas, brake], dtype=np.float32)
