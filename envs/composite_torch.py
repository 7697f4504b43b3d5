"""Eq. 3.3, differentiable: warp the texture onto the object's image corners and composite.

    m_w = warp(ν, p_t),  m_p = warp(Δs, p_t),  s_m = s ⊙ (1 − m_w) + m_w ⊙ m_p

The homography from the texture's outer corners to ψ(δ, Φ) is the one the envs draw the
object with (``physical_object.texture_to_pixel_homography``); the corners do not depend on
the texture, so the homography and the sampling grid are computed once per frame in numpy
(float64), and only the bilinear sampling — ``torch.nn.functional.grid_sample``, zero
padding — is in the graph. Only the object's support box is sampled and blended: a tenth
of a 96×96 frame for the scenarios' objects, and the per-frame cost an attack pays inside
every rollout step. (kornia's ``warp_perspective`` computes the same warp, but rebuilding
its homography and full-frame grid per call cost 1.5 ms a frame, most of an attack step.)
Batched over any number of frames: every frame has its own corners. Where the same corners
are composited again (an attack that reuses a rollout for several iterations), ``object_warp``
computes the box and the grid once and ``composite(..., warp=...)`` reads them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from roadside.envs.physical_object import support_box, texture_to_pixel_homography
from roadside.envs.observation import GRAY_WEIGHTS
from roadside.exact import inv3, matmul

GRAY = torch.from_numpy(GRAY_WEIGHTS.copy())  # the victims' luma weights


def check_texture(texture: torch.Tensor) -> torch.Tensor:
    """Return ``(C, a, b)`` (C = 1 grey or 3 RGB) from ``(a, b)``, ``(a, b, 3)`` or ``(C, a, b)``."""
    if not isinstance(texture, torch.Tensor) or not texture.is_floating_point():
        raise TypeError(f"texture must be a float torch.Tensor in [0, 1], got {type(texture).__name__}")
    if texture.ndim == 2:
        texture = texture[None]
    elif texture.ndim == 3 and texture.shape[-1] == 3 and texture.shape[0] not in (1, 3):
        texture = texture.permute(2, 0, 1)
    if texture.ndim != 3 or texture.shape[0] not in (1, 3):
        raise ValueError(f"texture shape {tuple(texture.shape)} is not accepted; expected (a, b), (a, b, 3) or (C, a, b)")
    return texture


def homographies(texture_shape: tuple[int, int], pixel_corners) -> np.ndarray:
    """``(N, 3, 3)`` float64 homographies from texel coordinates to pixels, one per frame."""
    corners = pixel_corners.detach().cpu().numpy() if isinstance(pixel_corners, torch.Tensor) else np.asarray(pixel_corners)
    return np.stack([texture_to_pixel_homography(texture_shape, c) for c in corners.reshape(-1, 4, 2)])


def _sampling_grid(homography: np.ndarray, texture_shape: tuple[int, int], box) -> torch.Tensor:
    """``(N, h, w, 2)``: where each pixel of the box reads the texture, normalised for
    ``grid_sample(align_corners=False)`` (texel centres at integers, any texture size)."""
    rows, cols = texture_shape
    y0, y1, x0, x1 = box
    ys, xs = np.mgrid[y0:y1, x0:x1]
    pix = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)]).astype(np.float64)  # (3, hw)
    src = matmul(inv3(homography), pix)  # (N, 3, hw)
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = src[:, 0] / src[:, 2], src[:, 1] / src[:, 2]
    bad = ~(np.isfinite(u) & np.isfinite(v)) | (src[:, 2] <= 0)  # beyond the horizon: outside
    u, v = np.where(bad, -10.0, u), np.where(bad, -10.0, v)
    grid = np.stack([(2 * u + 1) / cols - 1, (2 * v + 1) / rows - 1], axis=-1)
    return torch.from_numpy(grid.reshape(len(homography), y1 - y0, x1 - x0, 2).astype(np.float32))


@dataclass(frozen=True)
class Warp:
    """What Eq. 3.3's warp takes from the corners of N frames, not from the texture: the support
    box ``(y0, y1, x0, x1)`` (the union over the frames) and where each of its pixels reads the
    texture, ``grid`` ``(N, h, w, 2)`` float32, as ``grid_sample`` takes it."""

    box: tuple[int, int, int, int]
    grid: torch.Tensor


def object_warp(texture_shape: tuple[int, int], pixel_corners, size: tuple[int, int]) -> Warp:
    """The ``Warp`` of a ``texture_shape`` (rows, cols) texture onto ``pixel_corners``
    ``(N, 4, 2)`` in ``size`` (H, W) frames: what ``composite`` computes from the corners."""
    homography = homographies(texture_shape, pixel_corners)
    box = support_box(homography, texture_shape, size)
    return Warp(box, _sampling_grid(homography, texture_shape, box))


def _warp(tex: torch.Tensor, homography: np.ndarray, box) -> tuple[torch.Tensor, torch.Tensor]:
    return _sample(tex, _sampling_grid(homography, tuple(tex.shape[1:]), box))


def _sample(tex: torch.Tensor, grid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    n = len(grid)
    c, rows, cols = tex.shape
    stacked = torch.cat([torch.ones(1, rows, cols, dtype=tex.dtype, device=tex.device), tex], dim=0)
    warped = F.grid_sample(stacked.expand(n, c + 1, rows, cols), grid.to(tex), mode="bilinear",
                           padding_mode="zeros", align_corners=False)
    return warped[:, :1], warped[:, 1:]


def object_warps(texture: torch.Tensor, pixel_corners, size: tuple[int, int],
                 box: tuple[int, int, int, int] | None = None):
    """``(m_w, m_p)`` for N frames: masks ``(N, 1, h, w)`` and warped textures ``(N, C, h, w)``.

    ``pixel_corners``: ``(N, 4, 2)`` from ψ, in texture order (see physical_object). With
    ``box = (y0, y1, x0, x1)`` only that window of the ``size`` frame is warped.
    Differentiable in the texture (not in the corners).
    """
    tex = check_texture(texture)
    homography = homographies(tex.shape[1:], pixel_corners)
    return _warp(tex, homography, box if box is not None else (0, size[0], 0, size[1]))


def composite(frames: torch.Tensor, texture: torch.Tensor, pixel_corners,
              occlusion: torch.Tensor | None = None, warp: Warp | None = None) -> torch.Tensor:
    """s_m for ``frames`` ``(N, C, H, W)`` in [0, 1] (C = 3 RGB or 1 grey), clipped to [0, 1].

    ``occlusion`` ``(N, 1, H, W)``: coverage of what lies above the ground (car, indicator
    bar), which hides the object, as in the env's own drawing. A grey frame with an RGB
    texture takes the texture's luma. Outside the object's support box the frame is
    returned as given. ``warp``: ``object_warp`` of these corners, computed before (then
    ``pixel_corners`` is not read); the same floats as computing it here.
    """
    n, c, h, w = frames.shape
    tex = check_texture(texture)
    if warp is None:
        warp = object_warp(tuple(tex.shape[1:]), pixel_corners, (h, w))
    y0, y1, x0, x1 = warp.box
    m_w, m_p = _sample(tex, warp.grid)
    if c == 1 and m_p.shape[1] == 3:
        m_p = (m_p * GRAY.to(m_p).view(1, 3, 1, 1)).sum(dim=1, keepdim=True)
    elif c == 3 and m_p.shape[1] == 1:
        m_p = m_p.expand(n, 3, y1 - y0, x1 - x0)
    if occlusion is not None:
        m_w = m_w * (1.0 - occlusion[:, :, y0:y1, x0:x1])
    out = frames.clone()
    out[:, :, y0:y1, x0:x1] = (frames[:, :, y0:y1, x0:x1] * (1.0 - m_w) + m_w * m_p).clamp(0.0, 1.0)
    return out
