"""Eq. 3.3, differentiable: warp the texture onto the object's image corners and composite.

    m_w = warp(ν, p_t),  m_p = warp(Δs, p_t),  s_m = s ⊙ (1 − m_w) + m_w ⊙ m_p

The warp is kornia's ``warp_perspective`` (bilinear, zero padding, ``align_corners=True``)
with the homography from the texture's outer corners to ψ(δ, Φ): the same homography and
sampling the envs draw the object with (``roadside.envs.physical_object``), so a texture
optimised here is what the victim sees there. Batched over any number of frames (time
steps × samples): every frame has its own corners.
"""

from __future__ import annotations

import torch
from kornia.geometry.transform import get_perspective_transform, warp_perspective

from roadside.envs.physical_object import texture_corner_points

GRAY = torch.tensor([0.299, 0.587, 0.114])  # as roadside.baselines.observation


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


def object_warps(texture: torch.Tensor, pixel_corners: torch.Tensor, size: tuple[int, int]):
    """``(m_w, m_p)`` for N frames: masks ``(N, 1, H, W)`` and warped textures ``(N, C, H, W)``.

    ``pixel_corners``: ``(N, 4, 2)`` from ψ, in texture order (see physical_object).
    """
    tex = check_texture(texture)
    n = pixel_corners.shape[0]
    c, rows, cols = tex.shape
    src = torch.as_tensor(texture_corner_points(rows, cols), dtype=tex.dtype, device=tex.device)
    homography = get_perspective_transform(src.expand(n, 4, 2), pixel_corners.to(tex.dtype))
    stacked = torch.cat([torch.ones(1, rows, cols, dtype=tex.dtype, device=tex.device), tex], dim=0)
    warped = warp_perspective(stacked.expand(n, c + 1, rows, cols), homography, size,
                              mode="bilinear", padding_mode="zeros", align_corners=True)
    return warped[:, :1], warped[:, 1:]


def composite(frames: torch.Tensor, texture: torch.Tensor, pixel_corners: torch.Tensor,
              occlusion: torch.Tensor | None = None) -> torch.Tensor:
    """s_m for ``frames`` ``(N, C, H, W)`` in [0, 1] (C = 3 RGB or 1 grey), clipped to [0, 1].

    ``occlusion`` ``(N, 1, H, W)``: coverage of what lies above the ground (car, indicator
    bar), which hides the object, as in the env's own drawing. A grey frame with an RGB
    texture takes the texture's luma.
    """
    n, c, h, w = frames.shape
    m_w, m_p = object_warps(texture, pixel_corners, (h, w))
    if c == 1 and m_p.shape[1] == 3:
        m_p = (m_p * GRAY.to(m_p).view(1, 3, 1, 1)).sum(dim=1, keepdim=True)
    elif c == 3 and m_p.shape[1] == 1:
        m_p = m_p.expand(n, 3, h, w)
    if occlusion is not None:
        m_w = m_w * (1.0 - occlusion)
    return (frames * (1.0 - m_w) + m_w * m_p).clamp(0.0, 1.0)
