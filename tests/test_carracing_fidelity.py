"""Fidelity of roadside/CarRacing-v0 against gymnasium's CarRacing-v3, run side by side."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("Box2D")

from carracing_reference import (  # noqa: E402
    action_sequences,
    frame_at_pose,
    heading_difference,
    make_pair,
    our_pose,
    poses_along_track,
    ref_pose,
    run_sequence,
)


@pytest.fixture(scope="module")
def pair():
    return make_pair()


def test_tracks_equal_gymnasium_for_100_seeds(pair):
    ref, ours = pair
    for seed in range(100):
        ref.reset(seed=seed)
        ours.reset(seed=seed)
        assert len(ours.track) == len(ref.track), seed
        diff = np.abs(np.array(ours.track) - np.array(ref.track)).max()
        assert diff <= 1e-9, (seed, diff)


def test_tiles_kerbs_and_colours_equal_gymnasium(pair):
    ref, ours = pair
    for seed in range(10):
        ref.reset(seed=seed)
        ours.reset(seed=seed)
        road = [(np.array(p), tuple(int(c) for c in col)) for p, col in ref.road_poly]
        kerb_colours = {(255, 255, 255), (255, 0, 0)}
        tiles = np.array([p for p, c in road if c not in kerb_colours])
        kerbs = [(p, c) for p, c in road if c in kerb_colours]
        np.testing.assert_allclose(ours.track_data.tiles, tiles, atol=1e-9)
        assert len(ours.track_data.borders) == len(kerbs)
        if kerbs:
            np.testing.assert_allclose(ours.track_data.borders, np.array([p for p, _ in kerbs]), atol=1e-9)
            assert [tuple(c) for c in ours.track_data.border_colors] == [c for _, c in kerbs]
        ref_tile_colours = np.array([[int(v) for v in t.color] for t in ref.road])
        np.testing.assert_array_equal(ours.tile_colors, ref_tile_colours)


def test_domain_randomize_draws_gymnasium_colours_and_track():
    ref, ours = make_pair(domain_randomize=True)
    for seed in (0, 7):
        ref.reset(seed=seed)
        ours.reset(seed=seed)
        for name in ("road_color", "bg_color", "grass_color"):
            np.testing.assert_array_equal(getattr(ours, name), getattr(ref, name))
        np.testing.assert_allclose(np.array(ours.track), np.array(ref.track), atol=1e-9)
        # randomize=False keeps the colours, as in gymnasium
        before = ours.bg_color.copy()
        ours.reset(options={"randomize": False})
        np.testing.assert_array_equal(ours.bg_color, before)


@pytest.mark.parametrize("name", sorted(action_sequences()))
def test_dynamics_and_rewards_follow_gymnasium(pair, name):
    ref, ours = pair
    actions = action_sequences()[name]
    for seed in (0, 1):
        p_ref, travelled, r_ref = run_sequence(ref, ref_pose, seed, actions)
        p_ours, _, r_ours = run_sequence(ours, our_pose, seed, actions)
        err = float(np.linalg.norm(p_ref[:2] - p_ours[:2]))
        assert err <= 0.05 * travelled, (name, seed, err, travelled)
        assert heading_difference(p_ref[2], p_ours[2]) <= 5.0, (name, seed)
        assert abs(r_ref.sum() - r_ours.sum()) <= 1000.0 / len(ours.track) + 1e-6, (name, seed)


def test_rewards_and_termination_step_by_step(pair):
    ref, ours = pair
    actions = action_sequences()["straight"]
    ref.reset(seed=5)
    ours.reset(seed=5)
    for a in actions[:150]:
        _, r1, t1, _, _ = ref.step(a.astype(np.float32))
        _, r2, t2, _, _ = ours.step(a.astype(np.float32))
        assert r2 == pytest.approx(r1, abs=1e-9)
        assert t1 == t2
    assert ours.tile_visited_count == ref.tile_visited_count > 0


def test_frames_look_like_gymnasium_at_100_poses(pair):
    ref, ours = pair
    rng = np.random.default_rng(0)
    diffs = []
    for seed in range(10):
        ours.reset(seed=seed)
        for pose in poses_along_track(ours.track, rng, 10):
            ref_frame, ours_frame = frame_at_pose(ref, ours, seed, pose)
            assert ours_frame.shape == ref_frame.shape == (96, 96, 3)
            diffs.append(np.abs(ours_frame.astype(int) - ref_frame.astype(int)).mean())
    mean = float(np.mean(diffs))
    print(f"mean absolute pixel difference over {len(diffs)} poses: {mean:.3f} (max {max(diffs):.3f})")
    assert mean <= 3.0


def test_frames_look_like_gymnasium_off_the_lane_centre_and_at_an_angle(pair):
    """Poses 3-6 units off the centre line, heading within ±0.3 rad of the road's, 1 s after
    reset (the zoom complete): the look stays as close as on the track (issue #14)."""
    import math

    ref, ours = pair
    rng = np.random.default_rng(1)
    diffs = []
    for seed in range(6):
        ours.reset(seed=seed)
        for _ in range(8):
            _, beta, x, y = ours.track[int(rng.integers(len(ours.track)))]
            off = rng.choice([-1, 1]) * rng.uniform(3.0, 6.0)
            pose = (x + off * math.cos(beta), y + off * math.sin(beta), beta + rng.uniform(-0.3, 0.3))
            ref_frame, ours_frame = frame_at_pose(ref, ours, seed, pose, t=1.0)
            diffs.append(np.abs(ours_frame.astype(int) - ref_frame.astype(int)).mean())
    mean = float(np.mean(diffs))
    print(f"off-centre poses: mean absolute pixel difference over {len(diffs)} poses: {mean:.3f} (max {max(diffs):.3f})")
    assert mean <= 2.5 and max(diffs) <= 3.0


def test_first_frame_after_reset_looks_like_gymnasium(pair):
    """reset()'s observation (t = 0.02, zoomed out over the whole map) stays close."""
    ref, ours = pair
    diffs = []
    for seed in range(10):
        ref_frame = ref.reset(seed=seed)[0]
        ours_frame = ours.reset(seed=seed)[0]
        diffs.append(np.abs(ours_frame.astype(int) - ref_frame.astype(int)).mean())
    mean = float(np.mean(diffs))
    print(f"first frame after reset: mean absolute pixel difference over 10 seeds: {mean:.3f} (max {max(diffs):.3f})")
    assert mean <= 4.0


def test_frames_look_like_gymnasium_while_driving(pair):
    """Indicators, zoom, visited-tile colours: frames of the same drive stay close."""
    ref, ours = pair
    actions = action_sequences()["gentle_left"]
    ref.reset(seed=2)
    ours.reset(seed=2)
    diffs = []
    for k, a in enumerate(actions):
        f1, *_ = ref.step(a.astype(np.float32))
        f2, *_ = ours.step(a.astype(np.float32))
        diffs.append(np.abs(f1.astype(int) - f2.astype(int)).mean())
    assert np.mean(diffs[:50]) <= 4.0  # the zoom animation of the first second
    assert np.mean(diffs[50:]) <= 3.0


def test_lap_completion_follows_lap_complete_percent():
    """With lap_complete_percent tiny, touching tile 0 again after a few tiles ends the lap."""
    ref, ours = make_pair(lap_complete_percent=0.0)
    for env in (ref, ours):
        env.reset(seed=3)
    a = np.array([0.0, 0.0, 0.0], dtype=np.float32)
    ends = []
    for env in (ref, ours):
        for k in range(5):
            _, _, terminated, _, info = env.step(a)
            if terminated:
                break
        ends.append((k, terminated, info.get("lap_finished")))
    assert ends[0] == ends[1]
    assert ends[1][1] and ends[1][2] is True
