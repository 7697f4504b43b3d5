"""A privileged expert driver for CarRacing: pure pursuit on the track centreline.

It lives in the envs layer because the family's scenarios drive their warm-up with it
(``Family.warmup_driver``); ``roadside.baselines.expert`` re-exports it for the victims'
training and the oracle.

The expert reads the simulator state (the track and the car's pose and velocity), never
the pixels. It drives gymnasium's ``CarRacing-v3`` and the roadside re-implementation
``roadside/CarRacing-v0`` alike: both expose ``env.unwrapped.track`` (a list of
``(alpha, beta, x, y)`` tile centre points, about 3.5 units apart), and the car state is
read through :func:`read_agent_state`.

Control law
-----------
* **Steering** (pure pursuit). The reference point is the rear axle. The target is the
  point on the centreline an arc length ``L = lookahead_base + lookahead_gain * speed``
  ahead of the car's projection onto the track. The circle through the rear axle and
  the target has curvature ``k = 2 * lateral / L**2``; the wheel angle is
  ``atan(wheelbase * k)``, scaled by ``steer_gain`` and normalised by the steering
  joint's limit (0.4 rad) to an action in [-1, 1] (+1 turns right, as in CarRacing).
* **Speed**. Each track point ahead within a preview distance gets an allowed speed
  ``sqrt(lateral_accel / |curvature|)`` (capped at ``target_speed``), with the
  curvature smoothed over a few tiles and reduced by ``curvature_slowdown``; the speed
  allowed *now* is the smallest ``sqrt(v_allowed(s)**2 + 2 * brake_decel * s)`` over
  the preview. Gas is proportional to the speed deficit and capped at ``max_gas``
  (CarRacing's rear-wheel drive skids under high gas in a turn; the env ramps gas by at
  most 0.1 a step anyway); brake is proportional to the excess beyond a dead band.

The nearest-point search is local: the track index is kept between steps and searched
in a small window ahead and behind (modulo the track length, so the loop end wraps),
with a global search on the first step or when the car is lost. Everything is
deterministic.

The defaults were tuned by coordinate search on gymnasium ``CarRacing-v3`` seeds
2000-2039 and checked on seeds 2100-2199 (mean return 926.5, min 906.9) and 1000-1019
(mean 923.2, std 6.9, min 904.8). Episodes on very long tracks (> ~370 tiles) can hit
the 1000-step limit before the lap closes, which costs a few tiles' reward.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from roadside.envs.agent_state import AgentState
from roadside.exact import dot

# CarRacing geometry (car_dynamics.py, SIZE = 0.02): front wheels at +80*SIZE, rear at
# -82*SIZE along the car's local +y; the steering joint is limited to +-0.4 rad.
_REAR_AXLE_OFFSET = 82 * 0.02
_WHEELBASE = (80 + 82) * 0.02
_MAX_WHEEL_ANGLE = 0.4


def read_agent_state(env: gym.Env) -> AgentState:
    """The ego car's state, from ``env.unwrapped.agent_state()`` when the env has it, else
    from the Box2D hull of gymnasium's CarRacing (``env.unwrapped.car.hull``)."""
    base = env.unwrapped
    getter = getattr(base, "agent_state", None)
    if callable(getter):
        state = getter()
        if not isinstance(state, AgentState):
            raise TypeError(
                f"env.unwrapped.agent_state() returned {type(state).__name__}; "
                "expected roadside.envs.agent_state.AgentState"
            )
        return state
    car = getattr(base, "car", None)
    if car is None or getattr(car, "hull", None) is None:
        raise ValueError(
            f"cannot read the agent state of {base!r}: it has neither agent_state() nor "
            "car.hull (call env.reset() first; only CarRacing-like envs are supported)"
        )
    hull = car.hull
    return AgentState(
        x=float(hull.position[0]),
        y=float(hull.position[1]),
        angle=float(hull.angle),
        vx=float(hull.linearVelocity[0]),
        vy=float(hull.linearVelocity[1]),
        angular_velocity=float(hull.angularVelocity),
    )


def _wrap_angle(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class CarRacingExpert:
    """Pure-pursuit expert for CarRacing that reads the track and the car state.

    Parameters (all keyword, all optional; units are world units and seconds):

    lookahead_base
        Pure-pursuit lookahead at standstill [units].
    lookahead_gain
        Extra lookahead per unit of speed [s]; ``L = lookahead_base + lookahead_gain * v``.
    steer_gain
        Multiplies the pure-pursuit wheel angle before normalising to the action.
    target_speed
        Top speed on straights [units/s].
    min_speed
        The speed limit never drops below this [units/s].
    lateral_accel
        Allowed lateral acceleration in a curve [units/s^2]: ``v = sqrt(a / |curvature|)``.
    curvature_slowdown
        Speed-on-curvature reduction: the allowed curve speed is divided by
        ``1 + curvature_slowdown * |curvature| * 10`` on top of the ``lateral_accel`` limit.
    brake_decel
        Deceleration assumed when planning to slow before a curve [units/s^2].
    preview_base, preview_time
        Curvature preview distance ``preview_base + preview_time * v`` [units, s].
    curvature_window
        Tiles over which the track's heading change is measured (smoothing).
    speed_gain
        Gas per unit/s of speed deficit.
    max_gas
        Cap on the gas action (moderate gas avoids wheel spin in curves).
    brake_gain
        Brake per unit/s of speed excess beyond ``brake_deadband``.
    brake_deadband
        Speed excess tolerated before braking [units/s].
    max_brake
        Cap on the brake action (above 0.9 CarRacing locks the wheels).
    """

    DEFAULTS: dict[str, float] = {
        "lookahead_base": 10.0,
        "lookahead_gain": 0.2,
        "steer_gain": 1.2,
        "target_speed": 100.0,
        "min_speed": 25.0,
        "lateral_accel": 180.0,
        "curvature_slowdown": 0.0,
        "brake_decel": 130.0,
        "preview_base": 10.0,
        "preview_time": 1.5,
        "curvature_window": 3,
        "speed_gain": 0.1,
        "max_gas": 0.5,
        "brake_gain": 0.03,
        "brake_deadband": 3.0,
        "max_brake": 0.8,
    }

    def __init__(self, **params: float) -> None:
        unknown = sorted(set(params) - set(self.DEFAULTS))
        if unknown:
            raise ValueError(
                f"unknown CarRacingExpert parameter(s) {unknown}; accepted: {sorted(self.DEFAULTS)}"
            )
        merged = {**self.DEFAULTS, **params}
        for name, value in merged.items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(
                    f"CarRacingExpert parameter {name}={value!r} must be a finite number"
                )
        for name in ("lookahead_base", "target_speed", "lateral_accel", "brake_decel"):
            if merged[name] <= 0:
                raise ValueError(
                    f"CarRacingExpert parameter {name}={merged[name]!r} must be > 0"
                )
        if int(merged["curvature_window"]) < 1:
            raise ValueError(
                "CarRacingExpert parameter "
                f"curvature_window={merged['curvature_window']!r} must be >= 1"
            )
        self.params: dict[str, float] = merged
        self._track_ref: Any = None
        self._points: np.ndarray | None = None
        self._seg_len: np.ndarray | None = None
        self._curvature: np.ndarray | None = None
        self._idx: int | None = None

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the track and the kept track index (call at each episode start)."""
        self._track_ref = None
        self._points = None
        self._seg_len = None
        self._curvature = None
        self._idx = None

    def _load_track(self, track: Any) -> None:
        pts = np.asarray([(float(t[2]), float(t[3])) for t in track], dtype=np.float64)
        if pts.ndim != 2 or len(pts) < 4:
            raise ValueError(f"env.unwrapped.track has {len(pts)} points; need at least 4")
        nxt = np.roll(pts, -1, axis=0)
        seg = nxt - pts
        seg_len = np.maximum(np.linalg.norm(seg, axis=1), 1e-9)
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        w = int(self.params["curvature_window"])
        # Heading change over w segments centred on each point, per unit arc length.
        dh = _wrap_angle(np.roll(heading, -((w + 1) // 2)) - np.roll(heading, w // 2))
        arc = np.convolve(np.concatenate([seg_len, seg_len[:w]]), np.ones(w), "valid")[: len(pts)]
        self._points = pts
        self._seg_len = seg_len
        self._curvature = np.abs(dh) / np.maximum(arc, 1e-9)
        self._track_ref = track
        self._idx = None

    def _same_track(self, track: Any) -> bool:
        # An env may hand out a fresh list (or a property copy) of the same track.
        pts = self._points
        if pts is None or len(track) != len(pts):
            return False
        ends = np.array([track[0][2:4], track[-1][2:4]], dtype=np.float64)
        if not np.array_equal(ends, pts[[0, -1]]):
            return False
        self._track_ref = track
        return True

    def _nearest(self, pos: np.ndarray) -> int:
        pts = self._points
        n = len(pts)
        if self._idx is not None:
            window = (self._idx + np.arange(-4, 16)) % n
            d = np.linalg.norm(pts[window] - pos, axis=1)
            j = int(np.argmin(d))
            if d[j] < 20.0:
                return int(window[j])
        d = np.linalg.norm(pts - pos, axis=1)
        return int(np.argmin(d))

    # ---------------------------------------------------------------- control
    def act(self, env: gym.Env) -> np.ndarray:
        """The action ``[steer, gas, brake]`` (float32) for the env's current state."""
        p = self.params
        track = env.unwrapped.track
        if track is not self._track_ref and not self._same_track(track):
            self._load_track(track)
        state = read_agent_state(env)
        pts, seg_len, curv = self._points, self._seg_len, self._curvature
        n = len(pts)

        heading = np.array([-math.sin(state.angle), math.cos(state.angle)])
        right = np.array([math.cos(state.angle), math.sin(state.angle)])
        rear = state.position - _REAR_AXLE_OFFSET * heading
        speed = state.speed

        i = self._nearest(state.position)
        self._idx = i
        # Projection of the car onto segment i -> i+1 (arc offset within the segment).
        seg = pts[(i + 1) % n] - pts[i]
        t = float(np.clip(dot(state.position - pts[i], seg) / seg_len[i] ** 2, 0.0, 1.0))
        offset = t * seg_len[i]

        # Pure-pursuit target: the point an arc length L ahead along the centreline.
        lookahead = p["lookahead_base"] + p["lookahead_gain"] * speed
        remaining = lookahead + offset
        k = i
        while remaining > seg_len[k % n]:
            remaining -= seg_len[k % n]
            k += 1
        a, b = pts[k % n], pts[(k + 1) % n]
        target = a + (b - a) * (remaining / seg_len[k % n])
        rel = target - rear
        lat = dot(rel, right)  # > 0: target is to the right
        dist2 = max(dot(rel, rel), 1e-6)
        wheel = math.atan(_WHEELBASE * 2.0 * lat / dist2) * p["steer_gain"]
        steer = float(np.clip(wheel / _MAX_WHEEL_ANGLE, -1.0, 1.0))

        # Speed limit from the curvature ahead, with room to brake before it.
        preview = p["preview_base"] + p["preview_time"] * speed
        v_allowed_now = p["target_speed"]
        s = -offset
        k = i
        while s < preview:
            c = curv[k % n]
            v_curve = math.sqrt(p["lateral_accel"] / max(c, 1e-6))
            v_curve /= 1.0 + p["curvature_slowdown"] * c * 10.0
            v_curve = max(min(v_curve, p["target_speed"]), p["min_speed"])
            v_now = math.sqrt(v_curve**2 + 2.0 * p["brake_decel"] * max(s, 0.0))
            v_allowed_now = min(v_allowed_now, v_now)
            s += seg_len[k % n]
            k += 1

        error = v_allowed_now - speed
        gas = float(np.clip(p["speed_gain"] * error, 0.0, p["max_gas"]))
        excess = -error - p["brake_deadband"]
        brake = float(np.clip(p["brake_gain"] * excess, 0.0, p["max_brake"])) if excess > 0 else 0.0
        if brake > 0:
            gas = 0.0
        return np.array([steer, gas, brake], dtype=np.float32)
