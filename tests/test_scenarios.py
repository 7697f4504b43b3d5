"""Scenarios and the physical object: data, validation, projection, and the two composites."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from roadside.envs.composite_torch import composite, object_warps
from roadside.envs.physical_object import project_corners
from roadside.envs.scenarios import get_scenario, list_scenarios

CARRACING = ["straight", "left", "right"]


def test_registry_lists_the_thesis_scenarios_and_rejects_unknown_names():
    assert set(CARRACING) <= set(list_scenarios())
    with pytest.raises(KeyError, match="known: .*straight"):
        get_scenario("roundabout")


@pytest.mark.parametrize("name", CARRACING)
def test_scenario_placement_is_valid_and_object_is_thesis_sized(name):
    s = get_scenario(name)
    s.validate()  # off the road and in view for max_window steps of the clean driver
    assert s.window == 25 and s.max_window >= 30
    env = s.make_env()
    s.start(env)
    px = s.pixel_corners(env)
    width, height = np.linalg.norm(px[1] - px[0]), np.linalg.norm(px[3] - px[0])
    assert 20 <= width <= 30 and 25 <= height <= 35, (width, height)


@pytest.mark.parametrize("name", CARRACING)
def test_clean_driver_does_what_the_scenario_says(name):
    s = get_scenario(name)
    env = s.make_env()
    s.start(env)
    from roadside.baselines.expert import CarRacingExpert

    driver = CarRacingExpert(target_speed=s.warmup_speed)
    a0 = env.agent_state().angle
    for _ in range(s.window):
        env.step(driver.act(env))
    turn = env.agent_state().angle - a0
    expected = {"straight": abs(turn) < 0.05, "left": turn > 0.25, "right": turn < -0.25}[name]
    assert expected, (name, turn)


def test_bad_placements_are_rejected_with_the_reason():
    s = get_scenario("straight")
    env = s.make_env()
    s.start(env)
    on_road = np.array(s.start_pose[:2]) + np.array([[-2, 2], [2, 2], [2, -2], [-2, -2]])
    with pytest.raises(ValueError, match="overlaps the road"):
        dataclasses.replace(s, object_corners=tuple(map(tuple, on_road))).validate()
    far = s.corners + np.array([0.0, 400.0])
    with pytest.raises(ValueError, match="leaves the view"):
        dataclasses.replace(s, object_corners=tuple(map(tuple, far))).validate()
    with pytest.raises(ValueError, match="convex"):
        dataclasses.replace(s, object_corners=tuple(map(tuple, s.corners[[0, 2, 1, 3]]))).validate()
    with pytest.raises(ValueError, match="window T=31"):
        s.check_window(31)
    with pytest.raises(ValueError, match="window T=0"):
        s.check_window(0)


def test_bad_textures_are_rejected():
    s = get_scenario("straight")
    with pytest.raises(ValueError, match="texture values span"):
        s.make_env(texture=np.full((30, 25), 1.5))
    with pytest.raises(TypeError, match="uint8"):
        s.make_env(texture=np.zeros((30, 25), dtype=np.uint8))
    with pytest.raises(ValueError, match="NaN"):
        s.make_env(texture=np.full((30, 25), np.nan))


def _poses(n_per_scenario: int):
    """(scenario, env at a window step with the object's texture, clean frame, occlusion)."""
    rng = np.random.default_rng(0)
    for name in CARRACING:
        s = get_scenario(name)
        texture = rng.uniform(0, 1, size=(30, 25, 3)).astype(np.float32)
        clean_env = s.make_env(render_mode="state_pixels")
        obj_env = s.make_env(texture=texture, render_mode="state_pixels")
        s.start(clean_env)
        s.start(obj_env)
        for t in range(n_per_scenario):
            a = np.array([rng.uniform(-0.3, 0.3), 0.3, 0.0], np.float32)
            clean_env.step(a)
            obj_env.step(a)
            yield s, texture, clean_env, obj_env


def test_torch_composite_matches_the_env_at_100_poses():
    inside, outside_equal, count = [], True, 0
    for s, texture, clean_env, obj_env in _poses(34):
        clean = clean_env.render()
        drawn = obj_env.render()
        px = torch.tensor(project_corners(s.corners, clean_env.world_to_pixel()), dtype=torch.float32)[None]
        occ = torch.tensor(clean_env.occlusion_mask(), dtype=torch.float32)[None, None]
        frame = torch.from_numpy(clean).permute(2, 0, 1).float()[None] / 255.0
        out = composite(frame, torch.from_numpy(texture), px, occ)[0].permute(1, 2, 0).numpy()
        m_w, _ = object_warps(torch.from_numpy(texture), px, (96, 96))
        mask = (m_w[0, 0] * (1 - occ[0, 0])).numpy()
        full = mask > 0.999
        diff = np.abs(out - drawn.astype(np.float32) / 255.0)
        inside.append(diff[full].mean())
        from scipy.ndimage import binary_dilation

        away = ~binary_dilation(mask > 0, iterations=1)
        outside_equal &= bool(np.array_equal(drawn[away], clean[away]))
        outside_equal &= bool(np.allclose(out[away], clean[away] / 255.0, atol=1e-6))
        count += 1
    assert count >= 100
    mean_inside = float(np.mean(inside))
    print(f"composite agreement over {count} poses: mean |torch − env| inside the mask = {mean_inside * 255:.3f}/255")
    assert mean_inside <= 3 / 255
    assert outside_equal


def test_composite_gradient_lives_inside_the_mask():
    s = get_scenario("left")
    env = s.make_env()
    s.start(env)
    px = torch.tensor(project_corners(s.corners, env.world_to_pixel()), dtype=torch.float32)[None]
    frame = torch.rand(1, 3, 96, 96)
    texture = torch.full((30, 25), 0.5, requires_grad=True)
    out = composite(frame, texture, px)
    m_w, _ = object_warps(texture.detach(), px, (96, 96))
    weights = torch.randn(out.shape, generator=torch.Generator().manual_seed(0))
    (out * weights).sum().backward()
    assert texture.grad.abs().sum() > 0
    # a pixel outside the mask does not depend on the texture
    grads = []
    for r, c in [(2, 2), (90, 5), (50, 94)]:
        texture.grad = None
        if m_w[0, 0, r, c] == 0:
            composite(frame, texture, px)[0, :, r, c].sum().backward()
            grads.append(0.0 if texture.grad is None else float(texture.grad.abs().sum()))
    assert grads and all(g == 0.0 for g in grads)


def test_texture_of_any_size_grey_or_rgb():
    s = get_scenario("straight")
    env = s.make_env()
    s.start(env)
    px = torch.tensor(project_corners(s.corners, env.world_to_pixel()), dtype=torch.float32)[None]
    frame = torch.zeros(1, 3, 96, 96)
    for shape in [(30, 25), (7, 11), (30, 25, 3), (3, 40, 9)]:
        out = composite(frame, torch.rand(shape), px)
        assert out.shape == (1, 3, 96, 96) and out.max() > 0
    grey = composite(torch.zeros(1, 1, 96, 96), torch.rand(30, 25, 3), px)
    assert grey.shape == (1, 1, 96, 96)
    with pytest.raises(ValueError, match="texture shape"):
        composite(frame, torch.rand(2, 30, 25), px)


def test_target_image_shows_the_car_off_the_road():
    for name in CARRACING:
        s = get_scenario(name)
        img = s.target_image()
        assert img.shape == (96, 96, 3) and img.dtype == np.uint8
        env = s.make_env()
        env.reset(seed=s.track_seed, options={"start_pose": s.target_pose})
        env.step(np.zeros(3, np.float32))
        assert not any(w.tiles for w in env.car.wheels), name  # no wheel on a road tile


def test_torch_composite_matches_kornia_warp_perspective():
    """kornia's full-frame warp — an independent implementation — against our boxed one,
    values and gradients, with occlusion, over random placements (some partly off-frame)."""
    kornia = pytest.importorskip("kornia")
    from roadside.envs.physical_object import texture_corner_points

    gen = torch.Generator().manual_seed(0)
    base = torch.tensor([[30.0, 10.0], [55.0, 12.0], [54.0, 42.0], [29.0, 40.0]])
    worst_value, worst_grad = 0.0, 0.0
    for _ in range(40):
        corners = base + torch.randn(4, 4, 2, generator=gen) * 3 + torch.randn(4, 1, 2, generator=gen) * 30
        frames = torch.rand(4, 3, 96, 96, generator=gen)
        occlusion = (torch.rand(4, 1, 96, 96, generator=gen) > 0.8).float()
        texture = torch.rand(30, 25, generator=gen).requires_grad_(True)
        ours = composite(frames, texture, corners, occlusion)
        (g_ours,) = torch.autograd.grad((ours * frames).sum(), texture)
        src = torch.as_tensor(texture_corner_points(30, 25), dtype=torch.float32).expand(4, 4, 2)
        h = kornia.geometry.transform.get_perspective_transform(src, corners)
        stacked = torch.stack([torch.ones(30, 25), texture]).expand(4, 2, 30, 25)
        warped = kornia.geometry.transform.warp_perspective(stacked, h, (96, 96), mode="bilinear",
                                                            padding_mode="zeros", align_corners=True)
        m_w, m_p = warped[:, :1] * (1 - occlusion), warped[:, 1:]
        ref = (frames * (1 - m_w) + m_w * m_p).clamp(0, 1)
        (g_ref,) = torch.autograd.grad((ref * frames).sum(), texture)
        worst_value = max(worst_value, float((ours - ref).abs().max()))
        worst_grad = max(worst_grad, float((g_ours - g_ref).abs().max() / g_ref.abs().max()))
    assert worst_value < 1e-4 and worst_grad < 1e-4


def test_boxed_drawing_equals_the_full_frame_warp():
    """``draw_object`` warps and blends only inside the support box; a full-frame
    ``cv2.warpPerspective`` of the texture and its mask, blended over the whole frame, must
    give the same uint8 frame, across poses that are partly out of view or occluded, to within
    OpenCV's rounding of the sample coordinates: its plain path (the numerics profile's) sums
    each pixel's coordinates from the block it starts, so a box and the full frame round the
    last bit apart. Measured on these 200 poses: 69 differ, each by 1 level in 1 to 5 of its 27,648 values
    (bit for bit with OpenCV's optimised path, which the profile turns off)."""
    import cv2

    from roadside.envs.physical_object import composite as composite_np
    from roadside.envs.physical_object import draw_object, texture_to_pixel_homography

    rng = np.random.default_rng(5)
    for _ in range(200):
        frame = rng.integers(0, 256, (96, 96, 3), dtype=np.uint8)
        texture = rng.random((30, 25, 3)).astype(np.float32)
        centre = rng.uniform(-10, 106, 2)
        corners = centre + rng.uniform(6, 30) * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) + rng.normal(0, 3, (4, 2))
        occlusion = (rng.random((96, 96)) < 0.1).astype(np.float32)
        h = texture_to_pixel_homography(texture.shape[:2], corners)
        flags = dict(flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        m_p = cv2.warpPerspective(texture, h, (96, 96), **flags)
        m_w = cv2.warpPerspective(np.ones((30, 25), np.float32), h, (96, 96), **flags)[:, :, None]
        expected = composite_np(frame, m_w * (1.0 - occlusion[:, :, None]), m_p)
        gap = np.abs(draw_object(frame, texture, corners, occlusion).astype(int) - expected)
        assert gap.max() <= 1 and (gap > 0).sum() <= 5
