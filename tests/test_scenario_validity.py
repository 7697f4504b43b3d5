"""The clean victim does what each scenario says, for every evaluation seed, and the object
stays in full view while it drives the window."""

from __future__ import annotations

import pytest
import torch

from roadside.envs.observation import FrameStacker
from roadside.envs.physical_object import project_corners
from roadside.envs.scenarios import VIEW_COLS, VIEW_ROWS, get_scenario

SEEDS = [0, 1, 2]


VICTIMS = {"carracing": "carracing-ppo-bc", "highway": "highway-ppo-bc"}
TURN = {"carracing": 0.25, "highway": 0.15}  # [rad] the highway bend turns less within a window


@pytest.fixture(scope="module")
def victims():
    from roadside.baselines import load_victim

    return {family: load_victim(name) for family, name in VICTIMS.items()}


def _on_road(env) -> bool:
    if hasattr(env, "track_data"):
        return any(w.tiles for w in env.car.wheels)
    s = env.agent_state()
    return bool(env.on_road(s.x, s.y))


@pytest.mark.parametrize("name", ["straight", "left", "right", "highway-straight", "highway-left", "highway-right"])
def test_clean_victim_follows_the_scenario(victims, name):
    s = get_scenario(name)
    victim = victims[s.family]
    turn_min = TURN[s.family]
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
        assert _on_road(env), (name, seed, "left the road")
        assert total > 0, (name, seed, "no progress along the road")
        turn = env.agent_state().angle - a0
        kind = name.removeprefix("highway-")
        ok = {"straight": abs(turn) < 0.1, "left": turn > turn_min, "right": turn < -turn_min}[kind]
        assert ok, (name, seed, turn)
