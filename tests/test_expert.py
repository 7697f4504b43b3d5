"""Tests of the privileged CarRacing expert (roadside.baselines.expert)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from roadside.baselines.expert import CarRacingExpert, evaluate_expert, read_agent_state
from roadside.envs.agent_state import AgentState


# --------------------------------------------------------------------------- fakes
class _FakeEnv:
    """A CarRacing-like env without physics: a circular track and a settable state."""

    def __init__(self, n: int = 200, radius: float = 100.0) -> None:
        self.n, self.radius = n, radius
        # Counter-clockwise circle; beta is the heading angle in CarRacing's convention.
        self.track = []
        for i in range(n):
            alpha = 2 * math.pi * i / n
            self.track.append(
                (alpha, alpha, radius * math.cos(alpha), radius * math.sin(alpha))
            )
        self.state = self.pose_at(0.0)
        self.unwrapped = self

    def pose_at(self, alpha: float, lateral: float = 0.0, speed: float = 30.0) -> AgentState:
        r = self.radius + lateral
        # CCW motion: heading (-sin a, cos a) with the car angle equal to alpha.
        return AgentState(
            x=r * math.cos(alpha),
            y=r * math.sin(alpha),
            angle=alpha,
            vx=-speed * math.sin(alpha),
            vy=speed * math.cos(alpha),
            angular_velocity=0.0,
        )

    def agent_state(self) -> AgentState:
        return self.state


def test_read_agent_state_prefers_agent_state_method() -> None:
    env = _FakeEnv()
    assert read_agent_state(env) is env.state


def test_read_agent_state_from_box2d_hull() -> None:
    hull = SimpleNamespace(
        position=(1.0, 2.0), angle=0.5, linearVelocity=(3.0, -4.0), angularVelocity=0.25
    )
    env = SimpleNamespace(unwrapped=SimpleNamespace(car=SimpleNamespace(hull=hull)))
    s = read_agent_state(env)
    assert (s.x, s.y, s.angle, s.vx, s.vy, s.angular_velocity) == (1.0, 2.0, 0.5, 3.0, -4.0, 0.25)
    assert s.speed == pytest.approx(5.0)


def test_read_agent_state_rejects_env_without_car() -> None:
    with pytest.raises(ValueError, match="agent_state"):
        read_agent_state(SimpleNamespace(unwrapped=SimpleNamespace(car=None)))


def test_unknown_parameter_is_named() -> None:
    with pytest.raises(ValueError, match="lookahed"):
        CarRacingExpert(lookahed=3.0)


def test_steer_sign_and_bounds_on_fake_track() -> None:
    env = _FakeEnv()
    expert = CarRacingExpert()
    # On a CCW circle the car must turn left (negative steer in CarRacing's convention).
    a = expert.act(env)
    assert a.shape == (3,) and a.dtype == np.float32
    assert a[0] < 0
    # Off to the outside of the circle (left of the road is inside): steer harder left.
    expert.reset()
    env.state = env.pose_at(0.0, lateral=+5.0)
    a_out = expert.act(env)
    expert.reset()
    env.state = env.pose_at(0.0, lateral=-5.0)
    a_in = expert.act(env)
    assert a_out[0] < a_in[0]
    for act in (a, a_out, a_in):
        assert -1.0 <= act[0] <= 1.0 and 0.0 <= act[1] <= 1.0 and 0.0 <= act[2] <= 1.0


def test_local_index_wraps_around_loop_end() -> None:
    env = _FakeEnv(n=200)
    expert = CarRacingExpert()
    indices = []
    for k in range(-6, 7):  # from 6 tiles before the loop end to 6 tiles after its start
        env.state = env.pose_at(2 * math.pi * (k + 0.3) / env.n)
        expert.act(env)
        indices.append(expert._idx)
    assert indices == [k % env.n for k in range(-6, 7)]


def test_fast_car_brakes_before_tight_curve() -> None:
    env = _FakeEnv(n=60, radius=12.0)  # a tight circle: curvature ~ 1/12
    expert = CarRacingExpert()
    env.state = env.pose_at(0.0, speed=90.0)
    a = expert.act(env)
    assert a[2] > 0 and a[1] == 0


# ----------------------------------------------------------- gymnasium CarRacing-v3
def _gym():
    pytest.importorskip("Box2D")
    return pytest.importorskip("gymnasium")


def test_act_shape_and_bounds_on_carracing() -> None:
    gym = _gym()
    env = gym.make("CarRacing-v3")
    try:
        env.reset(seed=3)
        expert = CarRacingExpert()
        for _ in range(120):
            a = expert.act(env)
            assert a.shape == (3,) and a.dtype == np.float32
            assert np.all(np.isfinite(a))
            assert -1.0 <= a[0] <= 1.0 and 0.0 <= a[1] <= 1.0 and 0.0 <= a[2] <= 1.0
            assert env.action_space.contains(a)
            env.step(a)
    finally:
        env.close()


def test_deterministic_same_seed_same_actions() -> None:
    gym = _gym()

    def rollout() -> np.ndarray:
        env = gym.make("CarRacing-v3")
        try:
            env.reset(seed=7)
            expert = CarRacingExpert()
            actions = []
            for _ in range(150):
                a = expert.act(env)
                actions.append(a)
                env.step(a)
            return np.stack(actions)
        finally:
            env.close()

    first, second = rollout(), rollout()
    np.testing.assert_array_equal(first, second)


def test_expert_completes_laps_on_carracing_v3() -> None:
    _gym()
    returns = evaluate_expert("CarRacing-v3", seeds=[1000, 1001], max_steps=1000)
    assert len(returns) == 2
    for seed, ret in zip([1000, 1001], returns):
        assert ret > 800, f"expert scored {ret:.1f} on CarRacing-v3 seed {seed}"
