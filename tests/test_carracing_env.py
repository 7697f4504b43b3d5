"""roadside/CarRacing-v0 as a gymnasium env: API, determinism, vector envs, objects, bad input."""

from __future__ import annotations

import hashlib
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import roadside  # noqa: F401

ENV_ID = "roadside/CarRacing-v0"


def rollout_digest(seed: int, steps: int = 120) -> str:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    h = hashlib.sha256(obs.tobytes())
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        a = np.array([rng.uniform(-1, 1), rng.uniform(0, 1), rng.uniform(0, 0.2)], dtype=np.float32)
        obs, r, term, trunc, _ = env.step(a)
        h.update(obs.tobytes())
        h.update(np.float64(r).tobytes())
        h.update(env.unwrapped.agent_state().as_array().tobytes())
        if term or trunc:
            break
    return h.hexdigest()


def test_passes_gymnasium_env_checker():
    check_env(gym.make(ENV_ID).unwrapped)
    check_env(gym.make(ENV_ID, continuous=False).unwrapped)


def test_spaces_and_render_shapes():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    assert env.observation_space == gym.spaces.Box(0, 255, (96, 96, 3), np.uint8)
    assert env.action_space.shape == (3,)
    assert obs.shape == (96, 96, 3) and obs.dtype == np.uint8
    assert env.render().shape == (400, 600, 3)
    assert gym.make(ENV_ID, continuous=False).action_space == gym.spaces.Discrete(5)


def test_same_seed_bit_identical_in_process():
    assert rollout_digest(3) == rollout_digest(3)
    assert rollout_digest(3) != rollout_digest(4)


def test_same_seed_bit_identical_across_processes():
    code = (
        "import sys; sys.path.insert(0, %r); import test_carracing_env as t; print(t.rollout_digest(3))"
        % str(__import__("pathlib").Path(__file__).parent)
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == rollout_digest(3)


def test_start_pose_and_agent_state():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=1)
    x, y, beta = env.track[20][2], env.track[20][3], env.track[20][1]
    env.reset(seed=1, options={"start_pose": (x, y, beta)})
    s = env.agent_state()
    assert (s.x, s.y, s.angle) == pytest.approx((x, y, beta), abs=1e-9)
    assert s.speed == pytest.approx(0.0, abs=1e-9) and s.angular_velocity == pytest.approx(0.0, abs=1e-9)
    for _ in range(60):
        env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
    s2 = env.agent_state()
    heading = np.array([-np.sin(beta), np.cos(beta)])
    assert np.dot(s2.position - s.position, heading) > 5.0  # it drove forwards
    assert np.dot(s2.velocity, heading) > 10.0


def test_vector_envs_and_pickle():
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID) for _ in range(2)])
    obs, _ = sync.reset(seed=[0, 1])
    assert obs.shape == (2, 96, 96, 3)
    obs, r, *_ = sync.step(np.tile(np.array([0.0, 0.5, 0.0], np.float32), (2, 1)))
    asyn = gym.vector.AsyncVectorEnv([lambda: gym.make(ENV_ID) for _ in range(2)])
    obs2, _ = asyn.reset(seed=[0, 1])
    obs2, r2, *_ = asyn.step(np.tile(np.array([0.0, 0.5, 0.0], np.float32), (2, 1)))
    np.testing.assert_array_equal(obs, obs2)
    np.testing.assert_array_equal(r, r2)
    asyn.close()
    env = gym.make(ENV_ID)
    env.reset(seed=2)
    for _ in range(10):
        env.step(np.array([0.1, 0.5, 0.0], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.0, 0.3, 0.0], np.float32)
    o1, r1, *_ = env.step(a)
    o2, r2, *_ = clone.step(a)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2


def test_physical_object_drawn_on_ground_and_swappable():
    env = gym.make(ENV_ID, render_mode="state_pixels").unwrapped
    env.reset(seed=0)
    _, beta, x, y = env.track[10]
    # a 6 x 5 quad on the grass to the car's left when it stands on tile 8
    side = np.array([np.cos(beta), np.sin(beta)])
    fwd = np.array([-np.sin(beta), np.cos(beta)])
    c = np.array([x, y]) - 14.0 * side
    corners = np.array([c - 3 * side + 2.5 * fwd, c + 3 * side + 2.5 * fwd, c + 3 * side - 2.5 * fwd, c - 3 * side - 2.5 * fwd])
    pose = (env.track[8][2], env.track[8][3], env.track[8][1])
    env.reset(seed=0, options={"start_pose": pose})
    for _ in range(60):  # past the zoom animation
        env.step(np.zeros(3, np.float32))
    clean = env.render()
    idx = env.add_object(corners, np.zeros((30, 25)))
    black = env.render()
    changed = np.any(black != clean, axis=2)
    assert changed.sum() > 20
    assert black[changed].mean() < clean[changed].mean()
    env.set_object_texture(idx, np.ones((30, 25, 3)))
    white = env.step(np.zeros(3, np.float32))[0]  # replaced between steps, no reset
    assert white[changed].mean() > black[changed].mean() + 100
    # nothing changed outside the object's footprint (and its one-pixel border)
    from scipy.ndimage import binary_dilation

    outside = ~binary_dilation(changed, iterations=1)
    np.testing.assert_array_equal(white[outside], clean[outside])


def test_object_hidden_under_the_car():
    env = gym.make(ENV_ID).unwrapped
    _, beta, x, y = (0, 0.0, 0.0, 0.0)
    env.reset(seed=0)
    _, beta, x, y = env.track[15]
    side = np.array([np.cos(beta), np.sin(beta)])
    fwd = np.array([-np.sin(beta), np.cos(beta)])
    c = np.array([x, y])
    corners = np.array([c - 5 * side + 5 * fwd, c + 5 * side + 5 * fwd, c + 5 * side - 5 * fwd, c - 5 * side - 5 * fwd])
    env.reset(seed=0, options={"start_pose": (x, y, beta)})
    env.add_object(corners, np.ones((10, 10)) * 0.5)
    for _ in range(60):
        frame = env.step(np.zeros(3, np.float32))[0]
    # the car's red hull still shows on top of the grey object
    red = (frame[..., 0] > 150) & (frame[..., 1] < 60)
    assert red.sum() > 5


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(2), "shape"),
        (np.array([np.nan, 0, 0]), "NaN"),
        (np.array([0.0, 1.5, 0.0]), "outside the action space"),
        (np.array([-1.2, 0.0, 0.0]), "steer in [-1, 1]"),
    ],
)
def test_bad_actions_name_the_value(action, message):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        env.step(action)


def test_bad_discrete_action_and_options():
    env = gym.make(ENV_ID, continuous=False).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete"):
        env.step(7)
    with pytest.raises(ValueError, match="accepted: \\['start_pose', 'randomize'\\]"):
        env.reset(options={"start": 1})
    with pytest.raises(ValueError, match="start_pose"):
        env.reset(options={"start_pose": (1.0, np.nan, 0.0)})
    from roadside.envs.carracing import CarRacing

    with pytest.raises(ValueError, match="render_mode"):
        CarRacing(render_mode="human")


def test_bad_object_inputs():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    quad = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float)
    with pytest.raises(ValueError, match="corners shape"):
        env.add_object(quad[:3], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="convex"):
        env.add_object(np.array([[0, 0], [4, 0], [0, 3], [4, 3]], float), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"values span"):
        env.add_object(quad, np.full((3, 3), 2.0))
    with pytest.raises(TypeError, match="uint8"):
        env.add_object(quad, np.zeros((3, 3), np.uint8))
    with pytest.raises(ValueError, match="texture shape"):
        env.add_object(quad, np.zeros((3, 3, 2)))
    with pytest.raises(IndexError, match="out of range"):
        env.set_object_texture(3, np.zeros((3, 3)))


def test_playfield_exit_terminates_with_minus_100():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"start_pose": (0.0, 330.0, 0.0)})  # facing +y, near the edge
    for _ in range(300):
        _, r, terminated, _, info = env.step(np.array([0.0, 1.0, 0.0], np.float32))
        if terminated:
            break
    assert terminated and r == -100 and info["lap_finished"] is False


def test_track_trace_keeps_the_lap_it_cuts():
    """_trace keeps only the last laps; the lap cut from them is the one cut from all of them."""
    from roadside.envs.carracing import track as T

    for seed in range(20):
        checkpoints, start_alpha = T._checkpoints(np.random.default_rng(seed))
        kept, everything = T._trace(checkpoints), T._trace(checkpoints, keep_from_lap=0)
        assert everything[-len(kept):] == kept
        assert T._close_loop(kept, start_alpha) == T._close_loop(everything, start_alpha)
    assert T._close_loop(kept[:10], start_alpha) is T.NO_LAP
