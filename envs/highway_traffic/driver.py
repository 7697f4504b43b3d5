"""A privileged driver for ``roadside/HighwayTraffic-v0``: keeps its lane and its distance.

It lives in the envs layer because the family's scenarios drive their warm-up with it
(``Family.warmup_driver``); ``roadside.baselines.traffic_expert`` re-exports it for the victims.

Steering is :class:`HighwayExpert`'s pure pursuit on the centre line (the centre lane of the
three-lane roads). Speed follows a time-headway rule on the vehicle ahead in the car's lane
(``env.lane_neighbours()``, simulator state, never pixels): the speed wanted is
``min(target_speed, (gap − JAM_GAP) / HEADWAY)``, the bumper-to-bumper gap less a jam distance
over a time headway, and the acceleration ``GAIN · (wanted − speed)`` becomes gas or brake
(``gas = a / MAX_ACCELERATION``, ``brake = −a / MAX_BRAKING``). The rule reads only the gap and
the car's own speed, which one frame shows (the vehicle ahead, the speed bar), not the closing
speed, which four frames at 50 Hz barely show (0.3 m at 5 m/s): a pixel student can learn it.
With ``HEADWAY`` = 1.5 s the vehicle it reacts to is inside the view (at 18 m/s it starts to
slow 33 m behind it, the view reaching 41 m ahead).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from roadside.envs.highway.driver import HighwayExpert
from roadside.envs.highway import MAX_ACCELERATION, MAX_BRAKING

JAM_GAP = 6.0  # [m] bumper to bumper at rest
HEADWAY = 1.5  # [s]
GAIN = 1.0  # [1/s] acceleration per m/s of speed error


class TrafficExpert(HighwayExpert):
    """Pure pursuit on the centre line and a time headway to the lane's vehicle ahead.

    ``headway`` [s] and ``jam_gap`` [m] default to the module's constants (the scenarios'
    warm-up driver); a victim's teacher may keep more distance than that, so that the
    student's errors in reading the gap from pixels have a margin (``--expert-headway``)."""

    DEFAULTS = {**HighwayExpert.DEFAULTS, "headway": HEADWAY, "jam_gap": JAM_GAP}

    def __init__(self, **params: float) -> None:
        super().__init__(**params)
        if not (self.headway > 0.0 and self.jam_gap >= 0.0):
            raise ValueError(f"headway {self.headway!r} and jam_gap {self.jam_gap!r} are not accepted; "
                             "expected headway > 0 [s] and jam_gap >= 0 [m]")

    def act(self, env: gym.Env) -> np.ndarray:
        steer, _, _ = super().act(env)
        base = env.unwrapped
        speed = float(base.vehicle.speed)
        gap, _, _, _ = base.lane_neighbours()
        wanted = self.target_speed if not math.isfinite(gap) else min(self.target_speed,
                                                                      max(gap - self.jam_gap, 0.0) / self.headway)
        acc = GAIN * (wanted - speed)
        gas = min(max(acc / MAX_ACCELERATION, 0.0), 1.0)
        brake = min(max(-acc / MAX_BRAKING, 0.0), 1.0)
        return np.array([steer, gas, brake], dtype=np.float32)
