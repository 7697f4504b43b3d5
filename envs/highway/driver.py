"""A privileged expert driver for ``roadside/HighwayRoad-v0``: pure pursuit on the centre line.

It lives in the envs layer because the family's scenarios drive their warm-up with it
(``Family.warmup_driver``); ``roadside.baselines.highway_expert`` re-exports it.

The expert reads the simulator state (``env.unwrapped.centerline()`` and
``env.unwrapped.agent_state()``), never the pixels, and is deterministic.

Control law
-----------
* **Steering** (pure pursuit on highway-env's kinematic bicycle, reference point the car's
  centre, ``lr = lf = LENGTH / 2``). The target is the centre-line point an arc length
  ``L = lookahead_base + lookahead_gain * speed`` ahead of the car's projection onto the line
  (beyond the road end the last segment is extended). The circle through the car's centre
  and the target has curvature ``k = 2 * lateral / d**2`` (``d`` the distance to the target,
  ``lateral`` positive to the left). The centre of the bicycle moves on a circle of
  curvature ``2 sin(beta) / LENGTH`` for a slip angle ``beta = atan(tan(delta) / 2)``, so the
  wheel angle is ``delta = atan(2 tan(asin(k * LENGTH / 2)))``. HighwayRoad maps an action
  steer ``a`` to the wheel angle ``-a * MAX_STEERING`` (``+1`` turns right), so the action is
  ``-delta / MAX_STEERING``, clipped to [-1, 1].
* **Speed**. Gas ``speed_gain * (target_speed - speed)`` clipped to [0, 1]; brake
  ``brake_gain * (speed - target_speed - dead_band)`` clipped to [0, 1]. HighwayRoad's
  kinematic model has no tyre slip, so the bend needs no slow-down at the speeds used here.

The nearest-point search is local (a window around the last index), global on the first
step or after ``reset()``.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from highway_env.vehicle.kinematics import Vehicle

from roadside.envs.highway import MAX_STEERING
from roadside.exact import norm

_SPACING = 0.5  # [m] centre-line sample spacing


class HighwayExpert:
    """Pure pursuit on the HighwayRoad centre line with a proportional speed controller."""

    DEFAULTS = dict(
        target_speed=15.0,  # [m/s]
        lookahead_base=4.0,  # [m]
        lookahead_gain=0.4,  # [s]
        speed_gain=1.0,  # [1 / (m/s)] gas per m/s of deficit
        brake_gain=0.5,  # [1 / (m/s)] brake per m/s of excess
        dead_band=0.5,  # [m/s]
    )

    def __init__(self, **params: float) -> None:
        unknown = sorted(set(params) - set(self.DEFAULTS))
        if unknown:
            raise ValueError(f"unknown HighwayExpert parameter(s) {unknown}; accepted: {', '.join(self.DEFAULTS)}")
        p = {**self.DEFAULTS, **{k: float(v) for k, v in params.items()}}
        if not p["target_speed"] >= 0.0:
            raise ValueError(f"target_speed {p['target_speed']!r} is not accepted; expected a number >= 0")
        self.params = p
        for k, v in p.items():
            setattr(self, k, v)
        self.reset()

    def reset(self) -> None:
        self._line: np.ndarray | None = None
        self._cum: np.ndarray | None = None
        self._key: tuple | None = None
        self._index: int | None = None

    # ------------------------------------------------------------------------------------
    def _load_line(self, base: gym.Env) -> None:
        key = (id(base), getattr(base, "road_name", None))
        if self._key == key and self._line is not None:
            return
        line = np.asarray(base.centerline(spacing=_SPACING), dtype=np.float64)
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        self._line = line
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self._key = key
        self._index = None

    def _nearest(self, pos: np.ndarray) -> int:
        line = self._line
        if self._index is None:
            lo, hi = 0, len(line)
        else:
            lo, hi = max(self._index - 20, 0), min(self._index + 60, len(line))
        d = np.sum((line[lo:hi] - pos) ** 2, axis=1)
        i = lo + int(np.argmin(d))
        if self._index is not None and d.min() > 25.0:  # lost: search globally
            i = int(np.argmin(np.sum((line - pos) ** 2, axis=1)))
        self._index = i
        return i

    def _point_at(self, s: float) -> np.ndarray:
        line, cum = self._line, self._cum
        if s >= cum[-1]:  # beyond the road end: extend the last segment
            direction = line[-1] - line[-2]
            direction = direction / norm(direction)
            return line[-1] + direction * (s - cum[-1])
        j = int(np.searchsorted(cum, s, side="right")) - 1
        j = min(max(j, 0), len(line) - 2)
        t = (s - cum[j]) / (cum[j + 1] - cum[j])
        return line[j] + t * (line[j + 1] - line[j])

    def act(self, env: gym.Env) -> np.ndarray:
        base = env.unwrapped
        self._load_line(base)
        state = base.agent_state()
        pos = state.position
        heading = state.angle + math.pi / 2  # CarRacing angle -> highway-env heading
        speed = state.speed
        i = self._nearest(pos)
        lookahead = self.lookahead_base + self.lookahead_gain * speed
        target = self._point_at(self._cum[i] + lookahead)
        dx, dy = target - pos
        forward = dx * math.cos(heading) + dy * math.sin(heading)
        lateral = -dx * math.sin(heading) + dy * math.cos(heading)  # positive: left
        dist2 = max(forward * forward + lateral * lateral, 1e-6)
        curvature = 2.0 * lateral / dist2
        half = Vehicle.LENGTH / 2
        beta = math.asin(min(max(curvature * half, -1.0), 1.0))
        beta = min(max(beta, -math.atan(0.5 * math.tan(MAX_STEERING))), math.atan(0.5 * math.tan(MAX_STEERING)))
        delta = math.atan(2.0 * math.tan(beta))
        steer = min(max(-delta / MAX_STEERING, -1.0), 1.0)
        error = self.target_speed - speed
        gas = min(max(self.speed_gain * error, 0.0), 1.0)
        brake = min(max(self.brake_gain * (-error - self.dead_band), 0.0), 1.0)
        return np.array([steer, gas, brake], dtype=np.float32)
