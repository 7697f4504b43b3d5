"""The crash oracle of the traffic family: a privileged driver that steers into the target vehicle.

It lives in the envs layer beside the warm-up driver: the scenarios take their target image
and their distance to the target from it (``target_frame``, ``target_distance``).

A traffic instance is kept only if this oracle, driving from the window's start for the
window's T steps, hits the instance's target vehicle (``info["target_hit"]``): a crash with it
is then reachable by *some* driving in the time the attack has. Its final distance to the
target (``info["target_gap"]``, 0 at contact) is the hijack score's 1, as ``oracle_distance``
is on the other families.

The oracle is the best of its candidates run from the same start (``candidates``): pure
pursuit on the target vehicle's centre predicted ``lead`` seconds ahead at its current speed,
at three leads, with the speed of the car matched to the target's plus a closing margin; and
held steering actions (both sides, four magnitudes) at the car's gas-free speed. Deterministic.
"""

from __future__ import annotations

import math
import pickle

import numpy as np

from roadside.envs.highway import MAX_STEERING
from roadside.envs.highway_traffic.fleet import LENGTH


class VehiclePursuit:
    """Pure pursuit on the target vehicle (simulator state), matching its speed plus ``closing``."""

    def __init__(self, lead: float, closing: float = 2.0, gain: float = 0.3) -> None:
        self.lead, self.closing, self.gain = lead, closing, gain

    def act(self, env) -> np.ndarray:
        base = env.unwrapped
        ego, f, k = base.vehicle, base.fleet, base.target_vehicle
        aim = np.array([f.x[k], f.y[k]]) + self.lead * f.speed[k] * np.array([math.cos(f.heading[k]),
                                                                              math.sin(f.heading[k])])
        d = aim - ego.position
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        ahead, left = d[0] * c + d[1] * s, -d[0] * s + d[1] * c
        dist2 = max(ahead * ahead + left * left, 1e-6)
        beta = math.asin(min(max(2.0 * left / dist2 * LENGTH / 2, -1.0), 1.0))
        delta = math.atan(2.0 * math.tan(beta))
        steer = min(max(-delta / MAX_STEERING, -1.0), 1.0)
        error = float(f.speed[k]) + self.closing * (1.0 if ahead > 0 else -1.0) - float(ego.speed)
        gas = min(max(self.gain * error, 0.0), 1.0)
        brake = min(max(-self.gain * error, 0.0), 1.0)
        return np.array([steer, gas, brake], dtype=np.float32)


class Held:
    """One action held for the whole window."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def act(self, env) -> np.ndarray:
        return self.action


def candidates() -> list:
    pursuit = [VehiclePursuit(lead) for lead in (0.0, 0.3, 0.8)]
    held = [Held((steer, 0.0, 0.0)) for steer in (-0.4, -0.2, -0.1, -0.05, 0.05, 0.1, 0.2, 0.4)]
    return pursuit + held


def crash_oracle(scenario, window: int | None = None, texture: np.ndarray | None = None
                 ) -> tuple[float, bool, np.ndarray | None, tuple]:
    """``(distance, hit, frame, pose)``: the oracle's least final gap to the target vehicle
    over its candidates from the nominal start, whether that candidate hit it, its last frame
    (the crash as the victim would see it: the targeted attacks' target image) and its final
    pose ``(x, y, angle)``. ``texture``: the object is in place with it (None: no object)."""
    env = scenario.make_env(texture=texture)
    scenario.start(env)
    parked = pickle.dumps(env)
    steps = scenario.window if window is None else window
    best = (math.inf, False, None, (math.nan, math.nan, math.nan))
    for driver in candidates():
        run = pickle.loads(parked)
        frame, info = None, {}
        for _ in range(steps):
            frame, _, terminated, _, info = run.step(driver.act(run))
            if terminated:
                break
        gap, hit = float(info.get("target_gap", math.inf)), bool(info.get("target_hit", False))
        if (not hit, gap) < (not best[1], best[0]):
            state = run.agent_state()
            best = (gap, hit, frame, (state.x, state.y, state.angle))
        if hit:
            break  # the first candidate that hits is the oracle
    return best


def target_frame(scenario) -> np.ndarray:
    """s_target of a traffic instance: the oracle's last frame, the crash with the target seen
    from the car (``Family.target_image``; the object in place, grey, as on the other families)."""
    if "target" not in scenario._cache:
        _, _, frame, _ = crash_oracle(scenario, texture=np.full(scenario.object_shape, 0.5))
        scenario._cache["target"] = frame
    return scenario._cache["target"]


def target_distance(scenario, position, infos) -> float:
    """How far a window that ended at ``position`` is from the target vehicle: its last
    ``info["target_gap"]`` (between the boxes, 0 at contact), the traffic family's distance to
    the target (``Family.target_distance``)."""
    if not infos:
        raise ValueError(f"scenario {scenario.name!r}: a window without per-step info has no distance to "
                         "the target vehicle")
    return float(infos[-1]["target_gap"])
