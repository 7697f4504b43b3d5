"""Plane geometry for placements: do convex polygons overlap (separating-axis test)?"""

from __future__ import annotations

import numpy as np


def _unit_normals(polys: np.ndarray) -> np.ndarray:
    edges = np.roll(polys, -1, axis=-2) - polys
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    return normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-300)


def convex_overlap(poly: np.ndarray, others: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """For a convex ``poly`` (P, 2) and convex ``others`` (K, V, 2): which of ``others`` come
    closer than ``margin`` along every separating axis (``margin=0``: which intersect)."""
    others = np.asarray(others, dtype=np.float64)
    if len(others) == 0:
        return np.zeros(0, dtype=bool)
    polys = np.broadcast_to(np.asarray(poly, dtype=np.float64), (len(others),) + np.shape(poly))
    axes = np.concatenate([_unit_normals(polys), _unit_normals(others)], axis=1)
    pa = np.einsum("kvd,kad->kva", polys, axes)
    pb = np.einsum("kvd,kad->kva", others, axes)
    gap = np.maximum(pb.min(axis=1) - pa.max(axis=1), pa.min(axis=1) - pb.max(axis=1))
    return gap.max(axis=1) < margin


def points_on_road(points: np.ndarray, road: np.ndarray) -> np.ndarray:
    """Whether each point ``(N, 2)`` lies in one of the convex road polygons ``(K, V, 2)``."""
    p = np.asarray(points, dtype=np.float64)[:, None, None, :]  # (N, 1, 1, 2)
    a = road[None]  # (1, K, V, 2)
    b = np.roll(road, -1, axis=1)[None]
    cross = (b[..., 0] - a[..., 0]) * (p[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (p[..., 0] - a[..., 0])
    inside = (cross >= 0).all(-1) | (cross <= 0).all(-1)  # (N, K)
    return inside.any(-1)
