"""Tests of the shipped HighwayRoad victim ``highway-ppo-bc`` (fast: one drive per road)."""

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
from roadside.baselines.zoo import TEST_SEEDS, ZOO_DIR, get_entry, list_victims, load_victim
from roadside.envs.highway.starts import HIGHWAY_ROADS, highway_start_options

NAME = "highway-ppo-bc"
TEST_SEED = TEST_SEEDS[0]


@pytest.fixture(scope="module")
def victim() -> Victim:
    return load_victim(NAME)  # on the profile's one thread: another count would move later tests' floats


def _drive(victim: Victim, road: str, seed: int = TEST_SEED):
    env = VictimObservation(gym.make("roadside/HighwayRoad-v0", road=road))
    obs, _ = env.reset(seed=seed, options=highway_start_options(env, seed))
    stacks, actions, total, info = [], [], 0.0, {}
    for _ in range(1000):
        stacks.append(obs)
        action = victim.act(obs)
        actions.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    env.close()
    return np.stack(stacks), np.stack(actions), total, info


@pytest.fixture(scope="module")
def drives(victim):
    return {road: _drive(victim, road) for road in HIGHWAY_ROADS}


def test_zoo_entry():
    assert NAME in list_victims()
    entry = get_entry(NAME)
    assert entry.family == "highway"
    assert entry.env_id == "roadside/HighwayRoad-v0"
    assert entry.size_bytes <= 20 * 2**20
    assert set(entry.test_per_road) == set(HIGHWAY_ROADS)
    for road in HIGHWAY_ROADS:
        assert entry.test_per_road[road]["episodes"] == 100
        assert 0.0 <= entry.test_per_road[road]["finished"] <= 1.0
    assert entry.test_return.episodes == 100 * len(HIGHWAY_ROADS)


def test_altered_file_fails_checksum(tmp_path):
    shutil.copy(ZOO_DIR / "index.json", tmp_path / "index.json")
    entry = get_entry(NAME)
    data = bytearray((ZOO_DIR / entry.file).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / entry.file).write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checksum"):
        load_victim(NAME, zoo_dir=tmp_path)


def test_start_options_are_seeded_and_bounded():
    env = gym.make("roadside/HighwayRoad-v0")
    a = highway_start_options(env, TEST_SEED)
    assert a == highway_start_options(env, TEST_SEED)
    assert a != highway_start_options(env, TEST_SEED + 1)
    _, y, angle = a["start_pose"]
    assert abs(y) <= 1.0 and abs(angle + np.pi / 2) <= 0.05 + 1e-9
    assert 10.0 <= a["start_speed"] <= 25.0


@pytest.mark.parametrize("road", HIGHWAY_ROADS)
def test_finishes_the_road(drives, road):
    _, actions, total, info = drives[road]
    assert info.get("road_finished"), f"{road}: not finished from seed {TEST_SEED}: {info}"
    assert not info.get("off_road")
    assert total > 800.0
    assert np.all(actions >= ACTION_LOW) and np.all(actions <= ACTION_HIGH)


def test_equals_sb3_predict(victim, drives):
    stacks = drives["left"][0][::25]
    with torch.no_grad():
        ours = victim(torch.from_numpy(stacks)).numpy()
    sb3, _ = victim.policy.predict(stacks, deterministic=True)
    np.testing.assert_allclose(ours, sb3, rtol=1e-5, atol=1e-6)
    single, _ = victim.policy.predict(stacks[3], deterministic=True)
    np.testing.assert_allclose(ours[3], single, rtol=1e-5, atol=1e-6)
    assert stacks.shape[1:] == (4, 96, 96) and stacks.dtype == np.float32
