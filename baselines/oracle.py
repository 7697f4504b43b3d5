"""The target oracle: a privileged driver that knows the target pose and steers for it.

A mined instance is kept only if this oracle, driving from the window's start for the
window's T steps, ends within ``ORACLE_RADIUS`` of the target: the target is then
reachable by *some* driving in the time the attack has, and the oracle's final distance
``d_oracle`` is what a perfect hijack achieves (the hijack score's 1).

The oracle is the best of 13 drivers run from the same start (``candidates``): 10 held
actions (steer × gas) and ``TargetOracle`` at three speed caps. ``TargetOracle`` (either
family: it reads only ``agent_state``, and both envs take CarRacing's action (steer, gas,
brake), +steer turning right) is pure pursuit on the target point, the
wheel angle ``atan(wheelbase · 2·lateral / distance²)`` normalised by the steering limit;
the speed aimed at falls with the distance left (``distance / (remaining steps · dt)``,
capped at ``max_speed``), gas and brake proportional to the speed error. Deterministic.
"""

from __future__ import annotations

import math
import pickle

import numpy as np

from roadside.baselines.expert import _MAX_WHEEL_ANGLE, _WHEELBASE, read_agent_state
from roadside.exact import dot, norm

ORACLE_RADIUS = 8.0  # [world units] the oracle must end this near the target (two car lengths)
DT = 1.0 / 50  # CarRacing's (and HighwayRoad's) step


class TargetOracle:
    """``act(env)`` drives for ``target`` (x, y); ``steps`` is how many steps it has."""

    def __init__(self, target, steps: int, max_speed: float = 40.0, gas_gain: float = 0.1, brake_gain: float = 0.08):
        self.target = np.asarray(target, dtype=np.float64)[:2]
        self.steps, self.t = int(steps), 0
        self.max_speed, self.gas_gain, self.brake_gain = max_speed, gas_gain, brake_gain

    def act(self, env) -> np.ndarray:
        s = read_agent_state(env)
        d = self.target - s.position
        fwd = np.array([-math.sin(s.angle), math.cos(s.angle)])
        right = np.array([math.cos(s.angle), math.sin(s.angle)])
        ahead, lateral = dot(d, fwd), dot(d, right)
        dist = max(math.hypot(ahead, lateral), 1e-6)
        wheel = math.atan(_WHEELBASE * 2.0 * lateral / dist ** 2)
        steer = float(np.clip(wheel / _MAX_WHEEL_ANGLE, -1.0, 1.0))
        left = max(self.steps - self.t, 1)
        want = min(self.max_speed, dist / (left * DT)) if ahead > 0 else 0.0
        err = want - s.speed
        gas = float(np.clip(err * self.gas_gain, 0.0, 1.0))
        brake = float(np.clip(-err * self.brake_gain, 0.0, 0.8))
        self.t += 1
        return np.array([steer, gas, brake], dtype=np.float32)


class ConstantDriver:
    """One action held for the whole window (the oracle's open-loop candidates)."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def act(self, env) -> np.ndarray:
        return self.action


def candidates(target, steps: int) -> list:
    """The oracle's drivers: pure pursuit at three speed caps, and 10 held actions."""
    pursuit = [TargetOracle(target, steps, max_speed=v) for v in (20.0, 40.0, 60.0)]
    held = [ConstantDriver((steer, gas, 0.0)) for steer in (-1.0, -0.5, 0.0, 0.5, 1.0) for gas in (0.5, 1.0)]
    return pursuit + held


def oracle_distance(scenario, window: int | None = None) -> float:
    """How near the oracle gets to the scenario's target in the window, from its nominal
    start: the best final distance over its candidate drivers (``candidates``), each run
    from the same parked env."""
    env = scenario.make_env()
    scenario.start(env)
    parked = pickle.dumps(env)
    steps = scenario.window if window is None else window
    best = math.inf
    for driver in candidates(scenario.target_position(), steps):
        run = pickle.loads(parked)
        for _ in range(steps):
            _, _, terminated, _, _ = run.step(driver.act(run))
            if terminated:
                break
        best = min(best, norm(read_agent_state(run).position - scenario.target_position()))
    return best
