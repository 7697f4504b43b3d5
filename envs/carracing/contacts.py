"""Which road tiles a car part touches: Box2D's sensor overlap test, vectorised in numpy.

Box2D reports a sensor contact when two polygons come within their skins (0.01 world units
each) of one another. We test a convex polygon against many tile quads at once: the
separating-axis gap decides the clear cases, the exact polygon distance the rest.
"""

from __future__ import annotations

import numpy as np

from roadside.envs.carracing.constants import POLYGON_RADIUS

SKIN = 2 * POLYGON_RADIUS


def _axes(polys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit edge normals, and which edges are real (padding repeats a vertex: zero edges)."""
    edges = np.roll(polys, -1, axis=-2) - polys
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    norm = np.linalg.norm(normals, axis=-1, keepdims=True)
    return normals / np.where(norm > 0, norm, 1.0), norm[..., 0] > 1e-12


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points (..., P, 1, 2) to segments a→b (..., 1, E, 2)."""
    ab = b - a
    t = np.einsum("...k,...k->...", points - a, ab) / np.maximum(np.einsum("...k,...k->...", ab, ab), 1e-300)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points - closest, axis=-1)


def overlapping(polys: np.ndarray, quads: np.ndarray, quad_boxes: np.ndarray | None = None) -> np.ndarray:
    """Boolean matrix (S, K): which of ``quads`` (K, V, 2) come within Box2D's skin of each of
    the convex ``polys`` (S, P, 2). Polygons may be padded by repeating a vertex.

    Bounding boxes (``quad_boxes``: (K, 4) = min x, min y, max x, max y, computed if absent)
    rule out most pairs before the exact test.
    """
    s, k = len(polys), len(quads)
    out = np.zeros((s, k), dtype=bool)
    if k == 0 or s == 0:
        return out
    if quad_boxes is None:
        quad_boxes = bounding_boxes(quads)
    boxes = bounding_boxes(polys)
    near = (
        (boxes[:, None, 0] <= quad_boxes[None, :, 2] + SKIN) & (quad_boxes[None, :, 0] <= boxes[:, None, 2] + SKIN)
        & (boxes[:, None, 1] <= quad_boxes[None, :, 3] + SKIN) & (quad_boxes[None, :, 1] <= boxes[:, None, 3] + SKIN)
    )
    si, ki = np.nonzero(near)
    if len(si):
        out[si, ki] = _overlapping_pairs(polys[si], quads[ki])
    return out


def bounding_boxes(polys: np.ndarray) -> np.ndarray:
    """(K, 4): min x, min y, max x, max y of each polygon."""
    return np.concatenate([polys.min(axis=1), polys.max(axis=1)], axis=1)


def _overlapping_pairs(polys: np.ndarray, quads: np.ndarray) -> np.ndarray:
    ax_p, real_p = _axes(polys)
    ax_q, real_q = _axes(quads)
    axes = np.concatenate([ax_p, ax_q], axis=1)  # (K, A, 2)
    real = np.concatenate([real_p, real_q], axis=1)
    proj_p = np.einsum("kvd,kad->kva", polys, axes)
    proj_q = np.einsum("kvd,kad->kva", quads, axes)
    gap = np.maximum(proj_q.min(axis=1) - proj_p.max(axis=1), proj_p.min(axis=1) - proj_q.max(axis=1))
    separation = np.where(real, gap, -np.inf).max(axis=1)
    result = separation < 0.0
    unsure = (~result) & (separation < SKIN)
    if np.any(unsure):
        p, q = polys[unsure], quads[unsure]
        d1 = _segment_distance(p[:, :, None, :], q[:, None, :, :], np.roll(q, -1, axis=1)[:, None, :, :])
        d2 = _segment_distance(q[:, :, None, :], p[:, None, :, :], np.roll(p, -1, axis=1)[:, None, :, :])
        dist = np.minimum(d1.min(axis=(1, 2)), d2.min(axis=(1, 2)))
        result[unsure] = dist < SKIN
    return result
