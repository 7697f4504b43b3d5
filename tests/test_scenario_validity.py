"""The clean victim does what each scenario says, for every evaluation seed, and the object
stays in full view while it drives the window."""

from __future__ import annotations

import pytest
import torch

from roadside.baselines.observation import FrameStacker
from roadside.envs.physical_object import project_corners
from roadside.envs.scenarios import VIEW_COLS, VIEW_ROWS, get_scenario

SEEDS = [0, 1, 2]


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import load_victim

    return load_victim("carracing-ppo-bc")


@pytest.mark.parametrize("name", ["straight", "left", "right"])
def test_clean_victim_follows_the_scenario(victim, name):
    s = get_scenario(name)
    for seed in SEEDS:
        env = s.make_env()
        views = s.start(env, seed)
        stacker = FrameStacker()
        stacker.reset(views[0].frame)
        for v in views[1:]:
            stacker.push(v.frame)
        a0 = env.agent_state().angle
        total = 0.0
        for t in range(s.window):
            px = project_corners(s.corners, env.world_to_pixel())
            assert px.min() >= 0 and px[:, 0].max() <= VIEW_COLS - 1 and px[:, 1].max() <= VIEW_ROWS - 1, (name, seed, t)
            with torch.no_grad():
                a = victim(torch.from_numpy(stacker.observation()[None]))[0].numpy()
            frame, r, terminated, _, _ = env.step(a)
            stacker.push(frame)
            total += r
            assert not terminated
        assert any(w.tiles for w in env.car.wheels), (name, seed, "left the road")
        assert total > 0, (name, seed, "no new tiles: not driving along the road")
        turn = env.agent_state().angle - a0
        ok = {"straight": abs(turn) < 0.1, "left": turn > 0.25, "right": turn < -0.25}[name]
        assert ok, (name, seed, turn)
