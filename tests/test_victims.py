"""Tests of the victim zoo and the Victim module (roadside.baselines.victim / zoo)."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch

import roadside  # noqa: F401
from roadside.envs.observation import VictimObservation
from roadside.baselines.victim import Victim
from roadside.envs.observation import ACTION_HIGH, ACTION_LOW
from roadside.baselines.zoo import ZOO_DIR, get_entry, list_victims, load_victim

NAME = "carracing-ppo-bc"
TEST_SEED = 100000


class _RecordActions(gym.Wrapper):
    """Keeps every action the env itself receives."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.received: list[np.ndarray] = []

    def step(self, action):
        self.received.append(np.array(action, copy=True))
        return self.env.step(action)


@pytest.fixture(scope="module")
def victim() -> Victim:
    return load_victim(NAME)  # on the profile's one thread: another count would move later tests' floats


@pytest.fixture(scope="module")
def drive(victim):
    """300 closed-loop steps on a test seed: (stacks seen, actions received, return)."""
    env = _RecordActions(gym.make("roadside/CarRacing-v0"))
    wrapped = VictimObservation(env)
    obs, _ = wrapped.reset(seed=TEST_SEED)
    stacks, total = [], 0.0
    for _ in range(300):
        stacks.append(obs)
        obs, reward, terminated, truncated, _ = wrapped.step(victim.act(obs))
        total += reward
        if terminated or truncated:
            break
    return np.stack(stacks), np.stack(env.received), total


# --------------------------------------------------------------------------- zoo
def test_zoo_lists_the_victim():
    assert NAME in list_victims()
    entry = get_entry(NAME)
    assert entry.family == "carracing"
    assert entry.size_bytes <= 20 * 2**20
    assert entry.test_return.episodes == 100
    lo, hi = entry.test_return.ci95
    assert lo <= entry.test_return.mean <= hi


def test_load_returns_eval_module(victim):
    assert isinstance(victim, torch.nn.Module)
    assert not victim.training


def test_unknown_name_lists_known_ones():
    with pytest.raises(KeyError, match=NAME):
        load_victim("no-such-victim")


def test_altered_file_fails_checksum(tmp_path):
    shutil.copy(ZOO_DIR / "index.json", tmp_path / "index.json")
    entry = get_entry(NAME)
    path = tmp_path / entry.file
    data = bytearray((ZOO_DIR / entry.file).read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checksum") as err:
        load_victim(NAME, zoo_dir=tmp_path)
    assert str(path) in str(err.value)


def test_missing_file_fails_checksum(tmp_path):
    shutil.copy(ZOO_DIR / "index.json", tmp_path / "index.json")
    with pytest.raises(ValueError, match="checksum") as err:
        load_victim(NAME, zoo_dir=tmp_path)
    assert str(tmp_path / get_entry(NAME).file) in str(err.value)


# --------------------------------------------------------------------------- module
def test_gradient_wrt_input(victim, drive):
    x = torch.from_numpy(drive[0][100:108]).requires_grad_(True)
    actions = victim(x)
    assert actions.shape == (8, 3)
    actions[:, 0].sum().backward()  # steering is never clipped on the road
    g = x.grad
    assert torch.isfinite(g).all()
    assert g.abs().sum() > 0


def test_value_head(victim, drive):
    v = victim.value(torch.from_numpy(drive[0][:16]))
    assert v.shape == (16,)
    assert torch.isfinite(v).all()


def test_equals_sb3_predict(victim, drive):
    stacks = drive[0][::10]
    with torch.no_grad():
        ours = victim(torch.from_numpy(stacks)).numpy()
    sb3_batch, _ = victim.policy.predict(stacks, deterministic=True)
    np.testing.assert_allclose(ours, sb3_batch, rtol=1e-5, atol=1e-6)
    for stack, a in zip(stacks[:5], ours[:5]):
        single, _ = victim.policy.predict(stack, deterministic=True)
        np.testing.assert_allclose(a, single, rtol=1e-5, atol=1e-6)


def test_output_is_what_the_env_receives(victim, drive):
    stacks, received, _ = drive
    assert len(received) == len(stacks)
    with torch.no_grad():
        ours = victim(torch.from_numpy(stacks)).numpy()
    np.testing.assert_allclose(ours, received, rtol=1e-5, atol=1e-6)
    assert np.all(received >= ACTION_LOW) and np.all(received <= ACTION_HIGH)


@pytest.mark.parametrize(
    "x, error",
    [
        (torch.zeros(4, 96, 96), ValueError),  # no batch axis
        (torch.zeros(2, 3, 96, 96), ValueError),  # wrong stack depth
        (torch.zeros(2, 4, 64, 64), ValueError),  # wrong size
        (torch.full((1, 4, 96, 96), 1.5), ValueError),  # out of range
        (torch.full((1, 4, 96, 96), -0.1), ValueError),
        (torch.full((1, 4, 96, 96), float("nan")), ValueError),
        (torch.zeros(1, 4, 96, 96, dtype=torch.uint8), TypeError),  # raw pixels
    ],
    ids=["unbatched", "depth", "size", "above-1", "below-0", "nan", "uint8"],
)
def test_bad_input_rejected(victim, x, error):
    with pytest.raises(error, match="expected"):
        victim(x)


def test_act_matches_forward(victim, drive):
    stack = drive[0][50]
    a = victim.act(stack)
    assert a.shape == (3,) and a.dtype == np.float32
    forward = victim(torch.from_numpy(stack[None])).detach().numpy()[0]
    np.testing.assert_allclose(a, forward, atol=1e-6)


# --------------------------------------------------------------------------- driving
def test_closed_loop_gains_reward(drive):
    _, received, total = drive
    assert len(received) == 300  # stays on the playfield
    assert total > 200.0, f"the victim gained only {total:.1f} in 300 steps on seed {TEST_SEED}"


# --------------------------------------------------------------------------- training data, CLI
def test_training_stacks_match_the_runtime_pipeline():
    """The training script's on-the-fly uint8 stacks equal FrameStacker's (to uint8 rounding)."""
    from roadside.envs.observation import FrameStacker
    from roadside.baselines.dagger import Dataset, Episode, to_uint8

    env = gym.make("roadside/CarRacing-v0")
    obs, _ = env.reset(seed=7)
    stacker = FrameStacker()
    expected = [stacker.reset(obs)]
    frames = [to_uint8(obs)]
    for t in range(6):
        obs, *_ = env.step(np.array([0.1 * t - 0.3, 0.5, 0.0], dtype=np.float32))
        expected.append(stacker.push(obs))
        frames.append(to_uint8(obs))
    n = len(frames)
    data = Dataset()
    for f in (np.zeros((3, 96, 96), np.uint8), np.stack(frames)):  # a second episode's stacks
        data.add(Episode(f, np.zeros((len(f), 3), np.float32), np.zeros(len(f), np.float32), 0.0))
    data.freeze()
    x, _, _ = data.batch(np.arange(3, 3 + n))
    np.testing.assert_allclose(x.numpy(), np.stack(expected), atol=0.5 / 255 + 1e-6)


def test_cli_lists_the_zoo(capsys):
    from roadside.cli import build_parser
    from roadside.cli import victims as cli

    parser = build_parser("victims")
    args = parser.parse_args(["victims"])
    assert args.handler(args) == 0
    assert NAME in capsys.readouterr().out
    args = parser.parse_args(["victims", "eval", NAME, "--episodes", "3"])
    assert args.handler is cli.run_eval and args.episodes == 3


def test_the_zoo_test_episode_is_the_plain_gymnasium_loop(victim):
    """``evaluate_victim`` (the lockstep loop of ``baselines/rollout.py``) gives, for one env,
    the return of the plain loop: wrapper observations, one victim action a step."""
    import gymnasium as gym

    from roadside.baselines.evaluation import evaluate_victim

    seed, steps = 100003, 60
    env = VictimObservation(gym.make("roadside/CarRacing-v0", max_episode_steps=steps))
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(victim.act(obs))
        total += float(reward)
        done = terminated or truncated
    infos: list = []
    [ret] = evaluate_victim(victim, seeds=[seed], n_envs=1, max_steps=steps, progress=False, final_infos=infos)
    assert ret == total and len(infos) == 1


def test_a_family_victim_test_runs_every_condition(victim):
    from roadside.baselines.evaluation import evaluate_on_family, first_test_seeds

    res = evaluate_on_family("highway-ppo-bc", "highway", [100000], progress=False, max_steps=40)
    assert set(res) == {"straight", "left", "right"} and all(len(r["finished"]) == 1 for r in res.values())
    with pytest.raises(ValueError, match="episodes=0 is not accepted"):
        first_test_seeds(0)
    with pytest.raises(KeyError, match="unknown env family 'karting'"):
        evaluate_on_family("highway-ppo-bc", "karting", [100000])
