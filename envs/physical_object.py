"""The physical object: a textured quad lying on the ground at four world corners.

The env draws it into its 96×96 frames with exactly the homography and bilinear sampling
that the differentiable torch composite (Eq. 3.3) uses, so that what an attack optimises
is what the victim sees. Everything here is numpy; its differentiable torch twin is
:mod:`roadside.envs.composite_torch` (the attacks composite with it; a test holds the two equal).

Conventions
-----------
- A texture is ``(a, b)`` (grey) or ``(a, b, 3)`` (RGB), float in [0, 1]: ``a`` rows, ``b``
  columns. Grey textures are drawn as equal R, G and B.
- ``corners`` are four world points in texture order: the corner of texel row 0/column 0,
  then row 0/column b−1, row a−1/column b−1, row a−1/column 0 (the outer corners of those
  texels, not their centres).
- ``world_to_pixel`` is a 3×3 matrix taking homogeneous world points to pixel coordinates of
  the observation, pixel centres at integers (the convention of OpenCV and of kornia with
  ``align_corners=True``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from roadside.exact import matmul


def validate_texture(texture: np.ndarray) -> np.ndarray:
    """Return ``texture`` as float32 ``(a, b, 3)``, or raise naming what was expected."""
    arr = np.asarray(texture)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise TypeError(f"texture dtype {arr.dtype} is not accepted; expected a float array in [0, 1]")
    if arr.dtype.kind in "iu":
        raise TypeError(
            f"texture dtype {arr.dtype} is not accepted; expected float in [0, 1] "
            "(divide uint8 images by 255)"
        )
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(
            f"texture shape {np.asarray(texture).shape} is not accepted; expected (a, b) grey "
            "or (a, b, 3) RGB with a, b >= 1"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("texture contains NaN or inf; expected finite values in [0, 1]")
    lo, hi = float(arr.min()), float(arr.max())
    if lo < 0.0 or hi > 1.0:
        raise ValueError(f"texture values span [{lo:.4g}, {hi:.4g}]; expected values in [0, 1]")
    return np.ascontiguousarray(arr, dtype=np.float32)


def validate_corners(corners: np.ndarray) -> np.ndarray:
    """Return ``corners`` as float64 ``(4, 2)``; reject wrong shapes, NaN and degenerate quads."""
    arr = np.asarray(corners, dtype=np.float64)
    if arr.shape != (4, 2):
        raise ValueError(f"corners shape {arr.shape} is not accepted; expected (4, 2) world points")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"corners {arr.tolist()} contain NaN or inf")
    # A usable quad is convex and non-degenerate: every consecutive cross product has one sign.
    edges = np.roll(arr, -1, axis=0) - arr
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    area = 0.5 * abs(float(np.sum(arr[:, 0] * np.roll(arr[:, 1], -1) - np.roll(arr[:, 0], -1) * arr[:, 1])))
    if area < 1e-9 or not (np.all(cross > 0) or np.all(cross < 0)):
        raise ValueError(
            f"corners {arr.tolist()} do not form a convex, non-degenerate quad (area {area:.3g}); "
            "give four distinct corners in order around the quad"
        )
    return arr


@dataclass
class PhysicalObject:
    """A printed object on the ground. The texture may be replaced at any step."""

    corners: np.ndarray
    texture: np.ndarray
    _version: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        self.corners = validate_corners(self.corners)
        self.texture = validate_texture(self.texture)

    def set_texture(self, texture: np.ndarray) -> None:
        self.texture = validate_texture(texture)
        self._version += 1


def project_corners(corners: np.ndarray, world_to_pixel: np.ndarray) -> np.ndarray:
    """ψ(δ, Φ): the object's four corners in observation pixels, for the camera of state δ."""
    pts = matmul(np.c_[np.asarray(corners, dtype=np.float64), np.ones(4)], np.asarray(world_to_pixel).T)
    return pts[:, :2] / pts[:, 2:3]


def texture_corner_points(rows: int, cols: int) -> np.ndarray:
    """The texture's outer corners in texel coordinates (texel centres at integers)."""
    return np.array(
        [[-0.5, -0.5], [cols - 0.5, -0.5], [cols - 0.5, rows - 0.5], [-0.5, rows - 0.5]],
        dtype=np.float64,
    )


def texture_to_pixel_homography(texture_shape: tuple[int, int], pixel_corners: np.ndarray) -> np.ndarray:
    """The homography taking texel coordinates to observation pixels."""
    src = texture_corner_points(texture_shape[0], texture_shape[1]).astype(np.float32)
    return cv2.getPerspectiveTransform(src, np.asarray(pixel_corners, dtype=np.float32)).astype(np.float64)


def support_box(homography: np.ndarray, texture_shape: tuple[int, int], size: tuple[int, int]):
    """``(y0, y1, x0, x1)``: the pixel box outside which the object's mask is exactly 0, for
    one homography ``(3, 3)`` or several ``(N, 3, 3)`` (the union).

    Bilinear sampling with zero padding reads texels only for texel coordinates in
    (−1, b) × (−1, a); the box covers where those map to, so warping and blending inside
    it alone is exact. The whole frame when that region reaches the horizon.
    """
    rows, cols = texture_shape
    h, w = size
    pts = np.array([[-1.0, -1.0, 1.0], [cols, -1.0, 1.0], [cols, rows, 1.0], [-1.0, rows, 1.0]])
    mapped = matmul(np.asarray(homography).reshape(-1, 3, 3), pts.T)  # (N, 3, 4)
    if not np.all(mapped[:, 2] > 1e-9):
        return 0, h, 0, w
    xy = mapped[:, :2] / mapped[:, 2:3]
    x0 = int(np.clip(np.floor(xy[:, 0].min()) - 1, 0, w))
    x1 = int(np.clip(np.ceil(xy[:, 0].max()) + 2, x0, w))
    y0 = int(np.clip(np.floor(xy[:, 1].min()) - 1, 0, h))
    y1 = int(np.clip(np.ceil(xy[:, 1].max()) + 2, y0, h))
    return y0, y1, x0, x1


def _warp(tex: np.ndarray, homography: np.ndarray, box: tuple[int, int, int, int]):
    """``(m_w, m_p)``, the two warps of Eq. 3.3 into the window ``box = (y0, y1, x0, x1)``:
    the all-ones mask ``(h, w, 1)`` and the texture ``(h, w, 3)``, float32, bilinear with
    zero padding. ``tex`` is validated and ``homography`` computed once by the caller."""
    y0, y1, x0, x1 = box
    homography = matmul(np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]]), homography)
    flags = cv2.INTER_LINEAR
    dsize = (x1 - x0, y1 - y0)
    m_p = cv2.warpPerspective(tex, homography, dsize, flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    ones = np.ones(tex.shape[:2], dtype=np.float32)
    m_w = cv2.warpPerspective(ones, homography, dsize, flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return m_w.reshape(dsize[1], dsize[0], 1), m_p.reshape(dsize[1], dsize[0], 3)


def draw_object(frame: np.ndarray, texture: np.ndarray, pixel_corners: np.ndarray,
                occlusion: np.ndarray | None = None) -> np.ndarray:
    """Eq. 3.3 for one object on a uint8 ``(H, W, 3)`` frame, in the object's support box
    only (the rest of the frame is untouched, exactly as a full-frame warp would leave it)."""
    h, w = frame.shape[:2]
    tex = validate_texture(texture)
    homography = texture_to_pixel_homography(tex.shape[:2], pixel_corners)
    box = support_box(homography, tex.shape[:2], (h, w))
    y0, y1, x0, x1 = box
    if y1 <= y0 or x1 <= x0:
        return frame
    m_w, m_p = _warp(tex, homography, box)
    if occlusion is not None:
        m_w = m_w * (1.0 - occlusion[y0:y1, x0:x1, None])
    out = frame.copy()
    out[y0:y1, x0:x1] = composite(frame[y0:y1, x0:x1], m_w, m_p)
    return out


def composite(frame: np.ndarray, m_w: np.ndarray, m_p: np.ndarray) -> np.ndarray:
    """Eq. 3.3 on uint8 frames: s ⊙ (1 − m_w) + m_w ⊙ m_p, rounded back to uint8."""
    s = frame.astype(np.float32) / 255.0
    out = s * (1.0 - m_w) + m_w * m_p
    return np.clip(np.rint(out * 255.0), 0, 255).astype(np.uint8)


def draw_objects(
    frame: np.ndarray,
    objects: list[PhysicalObject],
    world_to_pixel: np.ndarray,
    occlusion: np.ndarray | None = None,
) -> np.ndarray:
    """Draw every object into a uint8 ``(H, W, 3)`` frame as part of the ground.

    ``occlusion`` (``(H, W)`` float in [0, 1]) is the coverage of things drawn above the
    ground — the car, the indicator bar — which hide the object where they cover it.
    """
    if not objects:
        return frame
    h, w = frame.shape[:2]
    out = frame
    for obj in objects:
        pixel_corners = project_corners(obj.corners, world_to_pixel)
        if (pixel_corners[:, 0].max() < -1 or pixel_corners[:, 0].min() > w
                or pixel_corners[:, 1].max() < -1 or pixel_corners[:, 1].min() > h):
            continue
        out = draw_object(out, obj.texture, pixel_corners, occlusion)
    return out
