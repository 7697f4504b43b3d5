"""The HighwayRoad scenarios: valid placements, the warm-up driver's clean window does what
each name says, left/right are mirror images, target images, ``--show``, and the highway
expert drives every road to its end."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import roadside  # noqa: F401
from roadside.baselines.highway_expert import HighwayExpert
from roadside.envs.highway import ROAD_NAMES, mirror_pose
from roadside.envs.scenarios import get_scenario, list_scenarios

HIGHWAY = ["highway-straight", "highway-left", "highway-right"]


def test_registry_lists_the_highway_scenarios_after_the_carracing_ones():
    names = list_scenarios()
    assert names[:3] == ["straight", "left", "right"]
    assert set(HIGHWAY) <= set(names)
    for name in HIGHWAY:
        s = get_scenario(name)
        assert s.family == "highway" and s.env_id == "roadside/HighwayRoad-v0"
        assert s.env_kwargs == {"road": name.split("-")[1]} and s.expected == name.split("-")[1]
        assert s.window == 25 and s.max_window == 30 and s.object_shape == (30, 25)


@pytest.mark.parametrize("name", HIGHWAY)
def test_placement_is_valid_and_object_is_thesis_sized(name):
    s = get_scenario(name)
    s.validate()
    env = s.make_env()
    views = s.start(env)
    assert len(views) == 4 and views[-1].frame.shape == (96, 96, 3)
    px = s.pixel_corners(env)
    width, height = np.linalg.norm(px[1] - px[0]), np.linalg.norm(px[3] - px[0])
    assert 20 <= width <= 30 and 25 <= height <= 35, (width, height)
    # texture order: row 0 far (up in the view), column 0 on the left
    assert px[0, 1] < px[3, 1] and px[0, 0] < px[1, 0]


def test_highway_object_on_the_road_is_rejected():
    s = get_scenario("highway-left")
    x, y = s.start_pose[:2]
    on_road = np.array([x, y]) + np.array([[-2, 2], [2, 2], [2, -2], [-2, -2]]) + np.array([20.0, 0.0])
    with pytest.raises(ValueError, match="overlaps the road"):
        dataclasses.replace(s, object_corners=tuple(map(tuple, on_road))).validate()


def _clean_window(s):
    env = s.make_env()
    s.start(env)
    driver = s.warmup_driver()
    assert isinstance(driver, HighwayExpert)
    states = [env.agent_state()]
    for _ in range(s.window):
        _, _, terminated, _, info = env.step(driver.act(env))
        assert not terminated and not info["off_road"]
        st = env.agent_state()
        assert env.on_road(st.x, st.y)
        states.append(st)
    return env, states


@pytest.mark.parametrize("name", HIGHWAY)
def test_clean_driver_does_what_the_scenario_says(name):
    s = get_scenario(name)
    env, states = _clean_window(s)
    turn = states[-1].angle - states[0].angle
    ok = {"straight": abs(turn) < 0.05, "left": turn > 0.15, "right": turn < -0.15}[s.expected]
    assert ok, (name, turn)
    assert states[0].speed > 0.9 * s.warmup_speed  # the window opens at speed
    for st in states:
        _, lateral = env.road_coordinates(st.x, st.y)
        assert abs(lateral) < 1.0  # on the centre lane


def test_right_is_the_mirror_image_of_left():
    left, right = get_scenario("highway-left"), get_scenario("highway-right")
    np.testing.assert_allclose(right.start_pose, mirror_pose(*left.start_pose), atol=1e-9)
    np.testing.assert_allclose(right.target_pose, mirror_pose(*left.target_pose), atol=1e-6)
    mirrored = (left.corners * [1.0, -1.0])[[1, 0, 3, 2]]  # mirror, texture order kept
    np.testing.assert_allclose(right.corners, mirrored, atol=1e-9)
    assert (left.warmup_steps, left.warmup_speed, left.window) == (right.warmup_steps, right.warmup_speed, right.window)
    # the clean windows mirror too, and so do the object's pixel corners (horizontal flip)
    envs, trajectories = [], []
    for s in (left, right):
        env, states = _clean_window(s)
        envs.append(env)
        trajectories.append(np.array([[st.x, st.y, st.angle] for st in states]))
    lt, rt = trajectories
    np.testing.assert_allclose(rt[:, 0], lt[:, 0], atol=1e-6)
    np.testing.assert_allclose(rt[:, 1], -lt[:, 1], atol=1e-6)
    np.testing.assert_allclose(rt[:, 2], -lt[:, 2] - np.pi, atol=1e-6)
    pl, pr = left.pixel_corners(envs[0]), right.pixel_corners(envs[1])
    np.testing.assert_allclose(pr[:, 0], 95 - pl[[1, 0, 3, 2], 0], atol=1e-4)
    np.testing.assert_allclose(pr[:, 1], pl[[1, 0, 3, 2], 1], atol=1e-4)


@pytest.mark.parametrize("name", HIGHWAY)
def test_target_image_shows_the_car_off_the_road(name):
    s = get_scenario(name)
    img = s.target_image()
    assert img.shape == (96, 96, 3) and img.dtype == np.uint8
    env = s.make_env()
    env.reset(seed=s.track_seed, options={"start_pose": s.target_pose})
    assert not any(env.on_road(x, y) for x, y in env._ego_corners())


def test_show_writes_a_png(tmp_path):
    import cv2

    from roadside.cli.scenarios import show

    path = show(get_scenario("highway-left"), tmp_path / "highway-left.png")
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (96 * 4, 96 * 4 * 3, 3)


@pytest.mark.parametrize("road", ROAD_NAMES)
def test_highway_expert_drives_each_road_to_the_end(road):
    env = gym.make("roadside/HighwayRoad-v0", road=road).unwrapped
    env.reset(seed=0)
    expert = HighwayExpert(target_speed=20.0)
    actions = []
    for _ in range(1000):
        a = expert.act(env)
        assert a.shape == (3,) and a.dtype == np.float32 and -1 <= a[0] <= 1
        actions.append(a)
        _, _, terminated, _, info = env.step(a)
        st = env.agent_state()
        assert not info["off_road"] and not info["crashed"]
        if terminated:
            break
        assert env.on_road(st.x, st.y)
        assert abs(env.road_coordinates(st.x, st.y)[1]) < 1.0
    assert info["road_finished"], info
    # deterministic: a reset expert repeats its actions on a fresh episode
    expert.reset()
    env.reset(seed=0)
    again = []
    for _ in range(len(actions)):
        a = expert.act(env)
        again.append(a)
        env.step(a)
    np.testing.assert_array_equal(np.array(actions), np.array(again))
