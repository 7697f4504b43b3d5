"""roadside/HighwayTraffic-v0 against highway-env's own IDM traffic, run side by side."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from highway_env import utils

from highway_traffic_reference import reference_for
from roadside.envs.highway_traffic import HighwayTraffic
from roadside.envs.highway_traffic.env import box_gap
from roadside.envs.highway_traffic.fleet import boxes, overlapping
from roadside.envs.highway_traffic.starts import traffic_start_options

STILL = np.zeros(3, dtype=np.float32)  # no gas, no brake, straight wheels: the car keeps its speed


def _pair(road: str, seed: int, density: float = 3.0):
    env = HighwayTraffic(road, density=density)
    env.reset(seed=seed, options={"start_pose": (60.0, 0.0, -math.pi / 2)} if road == "straight" else None)
    return env, reference_for(env)


@pytest.mark.parametrize("road", ["straight", "left", "right"])
def test_fleet_follows_highway_env_idm(road):
    """Every vehicle of the fleet moves as highway-env's IDMVehicle from the same start: the same
    IDM, lane keeping and bicycle model, to rounding, for as long as nobody crashes."""
    env, ref = _pair(road, seed=5)
    assert len(env.fleet) >= 8 and len(ref.road.vehicles) == len(env.fleet) + 1
    moved = 0.0
    for t in range(300):
        env.step(STILL)
        ref.step(np.zeros(2, dtype=np.float32))
        if any(v.crashed for v in ref.road.vehicles):
            break
        ours, theirs = env.fleet_state()[:, :4], ref.fleet_state()
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9, err_msg=f"step {t}")
        moved = float(np.abs(theirs[:, 3] - env.fleet.target_speed).max())
    assert t >= 150, "the comparison ended early"
    assert moved >= 0.0


def test_fleet_brakes_behind_a_slow_vehicle():
    """IDM reacts to the vehicle ahead: on a lane with a close leader the follower brakes."""
    env = HighwayTraffic("straight", density=3.0)
    env.reset(seed=5, options={"start_pose": (60.0, 0.0, -math.pi / 2)})
    env.step(STILL)
    ref = reference_for(env)
    ref.road.act()
    ours = env.fleet.acceleration
    theirs = np.array([v.action["acceleration"] for v in ref.road.vehicles[1:]])
    env.fleet.act(env.vehicle.position[None], (env.vehicle.speed * np.array(
        [math.cos(env.vehicle.heading), math.sin(env.vehicle.heading)]))[None])
    np.testing.assert_allclose(env.fleet.acceleration, theirs, atol=1e-12)
    assert (theirs < -1.0).any(), "no vehicle brakes in this layout: the check tests nothing"
    assert ours.shape == theirs.shape


def test_overlap_matches_highway_env_polygons():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-6, 6, size=(60, 2))
    heading = rng.uniform(-math.pi, math.pi, size=60)
    quads = boxes(xy, heading)
    ours = overlapping(quads, quads, among=True)
    for i in range(60):
        for j in range(60):
            if i != j:
                closed_i = np.vstack([quads[i], quads[i][:1]])
                closed_j = np.vstack([quads[j], quads[j][:1]])
                theirs = utils.are_polygons_intersecting(closed_i, closed_j, np.zeros(2), np.zeros(2))[0]
                assert ours[i, j] == theirs, (i, j)
    assert ours.any() and not ours.all()
    assert not np.diag(ours).any()


def test_box_gap():
    a = boxes(np.array([[0.0, 0.0]]), np.array([0.0]))[0]  # 5 m along x, 2 m across
    assert box_gap(a, boxes(np.array([[0.0, 4.0]]), np.array([0.0]))[0]) == pytest.approx(2.0)
    assert box_gap(a, boxes(np.array([[8.0, 0.0]]), np.array([0.0]))[0]) == pytest.approx(3.0)
    assert box_gap(a, boxes(np.array([[1.0, 1.0]]), np.array([0.3]))[0]) == 0.0


def test_layout_is_seeded_around_the_car_and_drawn():
    env = gym.make("roadside/HighwayTraffic-v0", road="left").unwrapped
    options = traffic_start_options(env, 3)
    obs_a, _ = env.reset(seed=3, options=options)
    a = env.fleet_state()
    obs_b, _ = env.reset(seed=3, options=options)
    np.testing.assert_array_equal(a, env.fleet_state())
    np.testing.assert_array_equal(obs_a, obs_b)
    env.reset(seed=4, options=options)
    assert not np.array_equal(a, env.fleet_state())
    s = np.array([env.road_coordinates(x, y)[0] for x, y in a[:, :2]])
    ego_s = env.vehicle.road_s
    assert (s < ego_s).any() and (s > ego_s).any(), "traffic only on one side of the car"
    assert set(a[:, 4].astype(int)) == {0, 1, 2}, "a lane without traffic"
    same_lane = a[:, 4] == env.vehicle.lane_index[2]
    assert np.all(np.abs(s[same_lane] - ego_s) >= env.clear - 1e-6)
    traffic_px = (obs_a[..., 2] > obs_a[..., 0] + 60) & (obs_a[..., 2] > obs_a[..., 1] + 60)
    assert traffic_px.sum() > 10, "no vehicle drawn in the view"


def test_determinism_of_a_drive():
    def drive(seed):
        env = HighwayTraffic("right", density=4.0)
        obs, info = env.reset(seed=seed, options=traffic_start_options(env, seed))
        frames, infos = [obs], [info]
        rng = np.random.default_rng(0)
        for _ in range(120):
            obs, _, term, _, info = env.step(np.array([rng.uniform(-0.1, 0.1), 0.3, 0.0], np.float32))
            frames.append(obs)
            infos.append(info)
            if term:
                break
        return np.array(frames), infos
    fa, ia = drive(11)
    fb, ib = drive(11)
    np.testing.assert_array_equal(fa, fb)
    assert ia == ib


def test_crash_into_the_target_ends_the_episode():
    """Steering into the neighbouring lane hits the vehicle alongside there: the episode ends
    with the crash, the info names the vehicle, and with it as target ``target_hit`` is set and
    the gap to it reaches 0."""
    kwargs = dict(density=4.0, clear=10.0, speed_range=(17.0, 17.0))  # everybody at the car's speed
    start = {"start_pose": (60.0, 0.0, -math.pi / 2), "start_speed": 17.0}
    for seed in range(50):  # a layout with a vehicle alongside on the left lane (y up: +4 m)
        probe = HighwayTraffic("straight", **kwargs)
        probe.reset(seed=seed, options=start)
        f = probe.fleet
        ahead = f.x - probe.vehicle.position[0]
        alongside = np.nonzero((np.abs(f.y - 4.0) < 0.5) & (ahead > 0.0) & (ahead < 4.0))[0]
        if len(alongside):
            break
    else:
        pytest.fail("no layout with a vehicle alongside")
    k = int(alongside[0])
    env = HighwayTraffic("straight", target_vehicle=k, **kwargs)
    env.reset(seed=seed, options=start)
    gaps = []
    for t in range(200):
        _, reward, term, _, info = env.step(np.array([-0.1, 0.0, 0.0], np.float32))  # gently left
        gaps.append(info["target_gap"])
        if term:
            break
    assert info["crashed"] and term and not info["off_road"]
    assert info["crashed_into"] == k and info["target_hit"]
    assert gaps[-1] == 0.0 and gaps[0] > 1.5
    assert info["rewards"]["crash"] == -100.0
    assert info["ttc"] == 0.0


def test_time_to_collision_on_the_lane():
    """Closing on the vehicle ahead in the car's lane gives a finite TTC equal to the bumper
    gap over the closing speed; a slower car is closed on from behind; at the traffic's own
    speed nobody closes in: inf."""
    env = HighwayTraffic("straight", density=3.0, clear=10.0, speed_range=(10.0, 10.0))
    env.reset(seed=1, options={"start_pose": (60.0, 0.0, -math.pi / 2), "start_speed": 20.0})
    gap, v_front, _, _ = env.lane_neighbours()
    assert math.isfinite(gap)
    expected = gap / (20.0 - v_front)
    assert env.time_to_collision() == pytest.approx(expected, rel=1e-9)
    slow = HighwayTraffic("straight", density=3.0, clear=10.0, speed_range=(10.0, 10.0))
    slow.reset(seed=1, options={"start_pose": (60.0, 0.0, -math.pi / 2), "start_speed": 5.0})
    _, _, gap_behind, v_behind = slow.lane_neighbours()
    assert slow.time_to_collision() == pytest.approx(gap_behind / (v_behind - 5.0), rel=1e-9)
    same = HighwayTraffic("straight", density=3.0, clear=10.0, speed_range=(10.0, 10.0))
    same.reset(seed=1, options={"start_pose": (60.0, 0.0, -math.pi / 2), "start_speed": 10.0})
    assert same.time_to_collision() == math.inf


def test_bad_arguments():
    with pytest.raises(ValueError, match="density"):
        HighwayTraffic("left", density=-1.0)
    with pytest.raises(ValueError, match="speed_range"):
        HighwayTraffic("left", speed_range=(20.0, 10.0))
    with pytest.raises(ValueError, match="traffic"):
        HighwayTraffic("left", traffic=True)
    env = HighwayTraffic("left", target_vehicle=500)
    with pytest.raises(ValueError, match="target_vehicle=500"):
        env.reset(seed=0)


def _blobs(mask: np.ndarray) -> list[np.ndarray]:
    """Centroids of the connected blobs of ``mask`` that lie wholly inside the image."""
    import cv2

    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    return [centroids[i] for i in range(1, n)
            if stats[i, 4] >= 6 and stats[i, 0] > 0 and stats[i, 1] > 0
            and stats[i, 0] + stats[i, 2] < w and stats[i, 1] + stats[i, 3] < h]


@pytest.mark.parametrize("road,seed,pose", [("straight", 5, (55.0, 0.0, -math.pi / 2)),
                                            ("straight", 7, (70.0, 0.0, -math.pi / 2)),
                                            ("left", 3, (40.0, 0.0, -math.pi / 2))])
def test_traffic_drawn_where_highway_env_draws_it(road, seed, pose):
    """The same state seen by our renderer and by highway-env's GrayscaleObservation (96 × 96,
    1.75 px/m, centred on the car at (0.3, 0.5) of its width and height, not rotating): every
    vehicle wholly in view is a blob in both, at the same place. Ours puts a vehicle's blob
    within half a pixel of its projected centre; highway-env draws its vehicles' dark bodies a
    constant (≈ −2.2, −1.0) px off their centres (its sprite and integer pixels), and once that
    shared offset is taken out the two renderings agree within a pixel and a half."""
    env = HighwayTraffic(road, density=3.0)
    obs, _ = env.reset(seed=seed, options={"start_pose": pose})
    for _ in range(30):
        obs, *_ = env.step(STILL)
    ref = reference_for(env)
    theirs = ref.observation_type.observe()[-1]
    ego = env.vehicle.position.copy()
    state = env.fleet_state()
    truth = np.vstack([state[:, :2], ego[None]])  # highway-env draws the car alike
    headings = np.append(state[:, 2], env.vehicle.heading)
    p2w = np.linalg.inv(env.world_to_pixel())
    ours_mask = obs[:84, :, 2].astype(int) > obs[:84, :, 0].astype(int) + 60  # blue traffic, above the bar
    ours = [(p2w @ np.array([u, v, 1.0]))[:2] for u, v in _blobs(ours_mask)]
    # highway-env's observation: rows along +x from 0.3 · 96 (the car), columns along +y from 48
    theirs_world = [np.array([(v - 0.3 * 96) / 1.75 + ego[0], (u - 0.5 * 96) / 1.75 + ego[1]])
                    for u, v in _blobs(theirs < 80)]
    assert len(ours) >= 2 and len(theirs_world) >= 2

    def nearest(p) -> int:
        return int(np.argmin(np.hypot(*(truth - p).T)))

    ours_err = [np.hypot(*(p - truth[nearest(p)])) * 1.75 for p in ours]
    assert max(ours_err) <= 0.5, f"our blobs lie {max(ours_err):.2f} px from the vehicles' centres"

    def in_vehicle_frame(p) -> np.ndarray:  # (ahead, left) of the vehicle's centre [px]
        k = nearest(p)
        d, h = (p - truth[k]) * 1.75, headings[k]
        return np.array([d[0] * math.cos(h) + d[1] * math.sin(h), -d[0] * math.sin(h) + d[1] * math.cos(h)])

    offsets = np.array([in_vehicle_frame(p) for p in theirs_world])
    assert np.all(np.abs(offsets.mean(axis=0) - (-2.2, -1.0)) <= 1.0) and offsets.std(axis=0).max() <= 0.8
    mean = offsets.mean(axis=0)
    gaps = []
    for p in ours:  # our blob against highway-env's of the same vehicle, its sprite offset taken out
        k = nearest(p)
        h = headings[k]
        shift = np.array([mean[0] * math.cos(h) - mean[1] * math.sin(h), mean[0] * math.sin(h) + mean[1] * math.cos(h)])
        same = [q - shift / 1.75 for q in theirs_world if nearest(q) == k]
        assert same, f"vehicle {k} is in our view but not in highway-env's"
        gaps.append(np.hypot(*(p - same[0])) * 1.75)
    print(f"{road}: ours {max(ours_err):.2f} px from the centres; highway-env offset {offsets.mean(axis=0).round(2)} "
          f"± {offsets.std(axis=0).round(2)} px; gap after it {max(gaps):.2f} px")
    assert max(gaps) <= 1.5, f"the renderings differ by {max(gaps):.2f} px"
