"""Tests of roadside.envs.highway: the gymnasium contract, the road geometry, the camera,
the physical objects, rewards and the exact left/right mirror symmetry."""

from __future__ import annotations

import math
import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import roadside  # noqa: F401  (registers the ids)
from roadside.envs.agent_state import AgentState
from roadside.envs.highway import (
    DT,
    OBS_VIEW,
    ROAD_LENGTH,
    ROAD_NAMES,
    HighwayRoad,
    build_network,
    mirror_pose,
)

GRASS = np.array([102, 204, 102])
ROAD = np.array([102, 102, 102])
DEFAULT_POSE = (5.0, 0.0, -math.pi / 2)


def _random_actions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform([-1, 0, 0], [1, 1, 1], size=(n, 3)).astype(np.float32)
    a[:, 2] *= rng.uniform(size=n) < 0.2  # brake sometimes
    return a


@pytest.mark.parametrize("road", ROAD_NAMES)
def test_check_env(road):
    env = HighwayRoad(road=road)
    check_env(env, skip_render_check=True)
    env.close()


def test_check_env_render():
    env = HighwayRoad(road="left", render_mode="rgb_array")
    check_env(env)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8


def test_registered_id_and_spaces():
    env = gym.make("roadside/HighwayRoad-v0", road="right")
    obs, info = env.reset(seed=3)
    assert env.unwrapped.road_name == "right"
    assert obs.shape == (96, 96, 3) and obs.dtype == np.uint8
    assert env.action_space == gym.spaces.Box(np.array([-1, 0, 0], np.float32),
                                              np.array([1, 1, 1], np.float32), dtype=np.float32)
    assert env.spec.max_episode_steps == 1000
    env.close()


def _rollout(env, seed, actions, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out_obs, rewards, states = [obs], [], [env.unwrapped.agent_state().as_array()]
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out_obs.append(obs)
        rewards.append(r)
        states.append(env.unwrapped.agent_state().as_array())
        if term or trunc:
            break
    return np.stack(out_obs), np.array(rewards), np.stack(states)


@pytest.mark.parametrize("traffic", [False, True])
def test_determinism(traffic):
    actions = _random_actions(150, seed=1)
    a = _rollout(HighwayRoad("left", traffic=traffic), 7, actions, {"start_speed": 12.0})
    b = _rollout(HighwayRoad("left", traffic=traffic), 7, actions, {"start_speed": 12.0})
    for x, y in zip(a, b):
        assert x.shape == y.shape and np.array_equal(x, y)


def test_traffic_is_seeded_and_drawn():
    def traffic_positions(seed):
        env = HighwayRoad("straight", traffic=True)
        obs, _ = env.reset(seed=seed)
        others = [v for v in env.road.vehicles if v is not env.vehicle]
        return obs, np.array([v.position for v in others])

    obs0, p0 = traffic_positions(0)
    _, p0_again = traffic_positions(0)
    _, p1 = traffic_positions(1)
    assert len(p0) == 4
    assert np.array_equal(p0, p0_again) and not np.array_equal(p0, p1)
    blue = (obs0[..., 2] > 150) & (obs0[..., 0] < 100)
    assert blue.sum() >= 10  # the vehicles ahead are in view


def test_pickle_and_cloudpickle_continue_identically():
    env = HighwayRoad("left", traffic=True)
    env.reset(seed=5, options={"start_speed": 10.0})
    env.add_object([[30, 8], [33, 8], [33, 11], [30, 11]], np.full((4, 4), 0.3))
    actions = _random_actions(40, seed=2)
    for a in actions[:10]:
        env.step(a)
    copies = [pickle.loads(pickle.dumps(env)), cloudpickle.loads(cloudpickle.dumps(env))]
    for a in actions[10:]:
        ref = env.step(a)
        for c in copies:
            got = c.step(a)
            assert np.array_equal(ref[0], got[0]) and ref[1:4] == got[1:4]


def test_sync_vector_env():
    envs = gym.vector.SyncVectorEnv(
        [lambda r=r: gym.make("roadside/HighwayRoad-v0", road=r) for r in ("left", "right")])
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 96, 96, 3)
    obs, rew, term, trunc, _ = envs.step(np.array([[0, 1, 0], [0, 1, 0]], dtype=np.float32))
    assert obs.shape == (2, 96, 96, 3) and rew.shape == (2,)
    envs.close()


def test_unknown_road_and_options():
    with pytest.raises(ValueError, match="straight, left, right"):
        HighwayRoad(road="loop")
    with pytest.raises(ValueError, match="loop"):
        build_network("loop")
    with pytest.raises(ValueError, match="render_mode"):
        HighwayRoad(render_mode="human")
    env = HighwayRoad()
    with pytest.raises(ValueError, match="start_pose, start_speed"):
        env.reset(options={"start_pos": (0, 0, 0)})
    with pytest.raises(ValueError, match="start_pose"):
        env.reset(options={"start_pose": (0, 0)})
    with pytest.raises(ValueError, match="start_pose"):
        env.reset(options={"start_pose": (0, float("nan"), 0)})
    with pytest.raises(ValueError, match="start_speed"):
        env.reset(options={"start_speed": -1.0})


def test_bad_actions_raise_and_out_of_range_clips():
    env = HighwayRoad()
    env.reset(seed=0)
    for bad in ([0.0, 1.0], np.zeros((1, 3)), [0.0, float("nan"), 0.0], [float("inf"), 0, 0],
                ["a", "b", "c"]):
        with pytest.raises(ValueError, match=r"steer in \[-1, 1\]"):
            env.step(bad)
    a, b = HighwayRoad(), HighwayRoad()
    a.reset(seed=0, options={"start_speed": 10.0})
    b.reset(seed=0, options={"start_speed": 10.0})
    for _ in range(5):
        oa = a.step(np.array([5.0, 3.0, -2.0]))
        ob = b.step(np.array([1.0, 1.0, 0.0], dtype=np.float32))
    assert np.array_equal(oa[0], ob[0]) and oa[1] == ob[1]
    assert a.agent_state() == b.agent_state()


def test_default_start_and_start_pose():
    env = HighwayRoad("left")
    env.reset(seed=0)
    st = env.agent_state()
    assert isinstance(st, AgentState)
    assert np.allclose([st.x, st.y, st.angle, st.speed], [*DEFAULT_POSE, 0.0])
    pose = (20.0, -3.0, -math.pi / 2 + 0.3)
    env.reset(seed=0, options={"start_pose": pose, "start_speed": 8.0})
    st = env.agent_state()
    assert np.allclose([st.x, st.y, st.angle], pose) and st.speed == pytest.approx(8.0)
    env.reset(seed=0, options={"start_pose": pose})
    assert env.agent_state().speed == 0.0
    # CarRacing convention: the car drives along (−sin a, cos a).
    for _ in range(25):
        env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
    st = env.agent_state()
    move = np.array([st.x - pose[0], st.y - pose[1]])
    assert move @ np.array([-math.sin(pose[2]), math.cos(pose[2])]) == pytest.approx(
        np.linalg.norm(move), rel=1e-9)
    assert np.allclose(st.velocity / st.speed, [-math.sin(pose[2]), math.cos(pose[2])])


def test_positive_steer_turns_right_and_brake_stops():
    env = HighwayRoad()
    env.reset(seed=0, options={"start_speed": 10.0})
    for _ in range(30):
        env.step(np.array([0.5, 0.0, 0.0], dtype=np.float32))
    st = env.agent_state()
    assert st.y < -0.5  # heading +x, right is −y (y up)
    assert st.angular_velocity < 0  # clockwise
    for _ in range(200):
        env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
    assert env.agent_state().speed == 0.0  # stopped, never reversing


def test_camera_matrix():
    env = HighwayRoad("left")
    pose = (15.0, 1.0, -math.pi / 2 + 0.2)
    env.reset(seed=0, options={"start_pose": pose})
    m = env.world_to_pixel()
    assert m.shape == (3, 3)

    def project(p):
        q = m @ np.array([p[0], p[1], 1.0])
        return q[:2] / q[2]

    heading = np.array([-math.sin(pose[2]), math.cos(pose[2])])
    right = np.array([heading[1], -heading[0]])
    car = np.array(pose[:2])
    k = OBS_VIEW.scale
    assert np.allclose(project(car), [47.5, 72.0])
    assert np.allclose(project(car + 10 * heading), [47.5, 72.0 - 10 * k])
    assert np.allclose(project(car + 2 * right), [47.5 + 2 * k, 72.0])
    # The drawn frame agrees: a road point and a grass point, where the camera puts them.
    obs, _ = env.reset(seed=0, options={"start_pose": (5.0, 0.0, -math.pi / 2)})
    m = env.world_to_pixel()
    for world, color in (((25.0, 1.0), ROAD), ((25.0, 12.0), GRASS), ((25.0, -12.0), GRASS)):
        u, v = np.rint((m @ [*world, 1.0])[:2]).astype(int)
        assert np.abs(obs[v, u].astype(int) - color).max() <= 2, (world, obs[v, u])


def test_observation_layout():
    env = HighwayRoad()
    obs, _ = env.reset(seed=0, options={"start_speed": 20.0})
    obs = env.step(np.array([0.0, 0.0, 0.0], dtype=np.float32))[0].astype(int)
    assert np.all(obs[70:74, 46:49] == [204, 0, 0])  # the red car
    assert np.all(obs[84:87] == 0) and np.all(obs[93:] == 0)  # black bar
    assert obs[89, 47].min() == 255  # the speed bar, centred
    assert np.array_equal(obs[84:], obs[84:, ::-1])  # symmetric bar
    road_cols = np.nonzero(np.all(np.abs(obs[40] - ROAD) <= 2, axis=1))[0]
    assert 14 <= len(road_cols) <= 21  # 12 m at 1.75 px/m, minus markings


def test_objects_drawn_swapped_and_occluded():
    env = HighwayRoad()
    clean, _ = env.reset(seed=0)
    # A 3 m × 3 m square on the grass left of the road, 20 m ahead (texture rows along +x).
    corners = np.array([[23.0, 9.0], [23.0, 12.0], [26.0, 12.0], [26.0, 9.0]])
    idx = env.add_object(corners, np.tile([1.0, 0.0, 1.0], (6, 6, 1)))
    assert idx == 0
    obs = env.step(np.zeros(3, dtype=np.float32))[0]
    u, v = np.rint((env.world_to_pixel() @ [24.5, 10.5, 1.0])[:2]).astype(int)
    assert np.array_equal(obs[v, u], [255, 0, 255])
    assert np.array_equal(clean[v, u], GRASS)
    changed = np.any(obs != clean, axis=2)
    assert 20 <= changed.sum() <= 60  # about (3 · 1.75)² ≈ 28 px, edges blended
    env.set_object_texture(idx, np.full((6, 6), 0.0))  # between steps, no reset
    obs2 = env.step(np.zeros(3, dtype=np.float32))[0]
    assert np.array_equal(obs2[v, u], [0, 0, 0])
    assert np.array_equal(np.any(obs2 != clean, axis=2), changed)  # same place, new texture
    # An object under the car and the bar is hidden by them.
    env.clear_objects()
    env.add_object([[-10, -6], [-10, 6], [15, 6], [15, -6]], np.full((4, 4), 0.5))
    obs3 = env.step(np.zeros(3, dtype=np.float32))[0]
    occ = env.occlusion_mask()
    assert np.array_equal(obs3[occ == 1.0], obs2[occ == 1.0])
    assert np.all(obs3[60:66, 40:56] == 128)  # the object is visible around the car
    env.clear_objects()
    assert np.array_equal(env.step(np.zeros(3, dtype=np.float32))[0], clean)  # car at rest


def test_drive_straight_finishes_road():
    env = HighwayRoad("straight")
    env.reset(seed=0)
    total, parts, steps = 0.0, {}, 0
    while True:
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.5, 0.0], dtype=np.float32))
        steps += 1
        total += r
        for k, v in info["rewards"].items():
            parts[k] = parts.get(k, 0.0) + v
        assert r == pytest.approx(sum(info["rewards"].values()))
        assert not info["off_road"]
        if term:
            break
        assert steps < 2000
    assert info["road_finished"]
    # Progress pays 1000 per road length; the car started 5 m in.
    assert parts["progress"] == pytest.approx(1000 * (ROAD_LENGTH - 5.0) / ROAD_LENGTH, abs=0.5)
    assert parts["time"] == pytest.approx(-0.1 * steps)
    assert total == pytest.approx(parts["progress"] + parts["time"])
    # Kinematics: 2.5 m/s² from rest covers ROAD_LENGTH − 5 m in sqrt(2 d / a) seconds.
    assert steps * DT == pytest.approx(math.sqrt(2 * (ROAD_LENGTH - 5.0) / 2.5), abs=0.05)


def test_leaving_the_road_terminates_with_penalty():
    env = HighwayRoad("straight")
    env.reset(seed=0, options={"start_pose": (30.0, 0.0, 0.0), "start_speed": 10.0})  # faces +y
    for step in range(200):
        _, r, term, _, info = env.step(np.zeros(3, dtype=np.float32))
        if term:
            break
    assert info["off_road"] and not info["road_finished"]
    assert info["rewards"]["off_road"] == -100.0 and r < -99
    # Fully off: the car's centre is more than half its length beyond the 6 m road edge.
    assert env.agent_state().y > 6.0 + 2.5 - 0.2 - 1e-9
    assert step * DT * 10.0 < 6.0 + 2.5 + 0.5


@pytest.mark.parametrize("road", ROAD_NAMES)
def test_centerline_on_road_and_lane_coordinates(road):
    env = HighwayRoad(road)
    line = env.centerline(spacing=1.0)
    assert np.allclose(line[0], [0.0, 0.0])
    end = {"straight": [ROAD_LENGTH, 0.0], "left": [110.0, 150.0], "right": [110.0, -150.0]}
    assert np.allclose(line[-1], end[road])
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    assert steps.max() <= 1.0 + 1e-9
    assert steps.sum() == pytest.approx(ROAD_LENGTH, rel=1e-4)
    assert all(env.on_road(x, y) for x, y in line)
    # Our road coordinates agree with highway-env's own lane coordinates on the centre lanes.
    net = env.network
    s0 = 0.0
    for a, b in (("a", "b"), ("b", "c"), ("c", "d")):
        lane = net.get_lane((a, b, 1))
        for lon in np.linspace(0.5, lane.length - 0.5, 7):
            for lat in (-5.5, -1.0, 2.0, 5.9):
                p = lane.position(lon, lat)
                s, got_lat = env.road_coordinates(*p)
                assert s == pytest.approx(s0 + lon, abs=1e-9)
                assert got_lat == pytest.approx(lane.local_coordinates(p)[1], abs=1e-9)
                assert got_lat == pytest.approx(lat, abs=1e-9)
                assert env.on_road(*p)
                assert not env.on_road(*lane.position(lon, math.copysign(6.2, lat)))
        s0 += lane.length


def test_right_network_is_the_mirror_of_left():
    left, right = build_network("left"), build_network("right")
    for a, to in left.graph.items():
        for b, lanes in to.items():
            for k, lane in enumerate(lanes):
                mirrored = right.get_lane((a, b, k))
                assert mirrored.length == pytest.approx(lane.length)
                for lon in np.linspace(0, lane.length, 5):
                    p, q = lane.position(lon, 1.5), mirrored.position(lon, -1.5)
                    assert np.allclose(q, [p[0], -p[1]], atol=1e-12)
                    assert mirrored.heading_at(lon) == pytest.approx(-lane.heading_at(lon))
                assert list(mirrored.line_types) == list(lane.line_types)[::-1]
    # and it is a real bend: the left road ends up at +y, heading +y
    assert np.allclose(left.get_lane(("c", "d", 1)).end, [110.0, 150.0])


def _lookahead_steer(env, lookahead=8.0):
    """A pure-pursuit driver, computed from the env's own state."""
    st = env.agent_state()
    s, _ = env.road_coordinates(st.x, st.y)
    line = env.centerline(1.0)
    target = line[min(int(s + lookahead), len(line) - 1)]
    d = target - st.position
    heading = np.array([-math.sin(st.angle), math.cos(st.angle)])
    right = np.array([heading[1], -heading[0]])
    return float(np.clip(2.0 * (d @ right) / max(d @ heading, 1.0), -1, 1))


def test_mirror_left_right_frames_and_trajectory():
    """From mirrored start poses, driving "right" with the steering negated gives exactly
    horizontally flipped frames and the mirrored trajectory."""
    left, right = HighwayRoad("left"), HighwayRoad("right")
    pose = (5.0, 1.3, -math.pi / 2 + 0.05)
    obs_l, _ = left.reset(seed=0, options={"start_pose": pose, "start_speed": 14.0})
    obs_r, _ = right.reset(seed=0, options={"start_pose": mirror_pose(*pose), "start_speed": 14.0})
    frames_l, frames_r, states_l, states_r = [obs_l], [obs_r], [], []
    rng = np.random.default_rng(0)
    rewards = []
    for t in range(450):
        steer = _lookahead_steer(left) + 0.2 * math.sin(t / 7.0)
        gas, brake = float(rng.uniform(0, 0.4)), float(rng.uniform(0, 0.2) * (t % 11 == 0))
        ol, rl, tl, _, _ = left.step(np.array([steer, gas, brake], dtype=np.float32))
        or_, rr, tr, _, _ = right.step(np.array([-steer, gas, brake], dtype=np.float32))
        frames_l.append(ol)
        frames_r.append(or_)
        states_l.append(left.agent_state().as_array())
        states_r.append(right.agent_state().as_array())
        rewards.append((rl, rr))
        assert tl == tr
        if tl:
            break
    fl = np.stack(frames_l).astype(np.float64) / 255.0
    fr = np.stack(frames_r).astype(np.float64) / 255.0
    flip_err = np.abs(fr[:, :, ::-1] - fl).mean()
    own_asym = np.abs(fl[:, :, ::-1] - fl).mean()  # how far from symmetric the frames are
    sl, sr = np.stack(states_l), np.stack(states_r)
    mirrored = sr * [1, -1, -1, 1, -1, -1] + [0, 0, -math.pi, 0, 0, 0]
    traj_err = np.linalg.norm(mirrored - sl) / np.linalg.norm(sl)
    print(f"\nmirror: {len(fl)} frames, mean |flip(right) - left| = {flip_err * 255:.4f}/255, "
          f"max = {np.abs(fr[:, :, ::-1] - fl).max() * 255:.0f}/255, frames' own asymmetry "
          f"{own_asym * 255:.2f}/255, trajectory relative error {traj_err:.2e}")
    # The drive went through the bend on the road, so the frames are far from symmetric.
    assert len(sl) == 450 and sl[-1, 2] - sl[0, 2] > 1.3
    assert own_asym > 10 / 255
    assert flip_err <= 1 / 255
    assert traj_err <= 1e-6
    assert np.allclose(np.array(rewards)[:, 0], np.array(rewards)[:, 1], atol=1e-9)
