"""Small linear algebra without BLAS, for the measured paths of the envs and metrics.

numpy hands ``@``, ``dot``, ``linalg.norm`` of a vector and ``linalg.inv`` to its BLAS
(OpenBLAS), whose kernels are chosen by the CPU's core type and accumulate in their own order:
``OPENBLAS_CORETYPE=Haswell`` on an AVX-512 machine changes the re-evaluated floats. These
functions compute the same products as explicit element-wise sums in a fixed order (no fused
multiply-add, which numpy's element-wise ops never use), so they give the same bits on every
CPU. They are meant for the small matrices of geometry (2–3 columns), not for heavy algebra.
"""

from __future__ import annotations

import numpy as np


def matmul(a, b) -> np.ndarray:
    """``a @ b`` (with numpy's broadcasting of stacks), summed over the inner index k = 0, 1, …
    in order. A 1-D ``b`` is a vector: ``(..., n) @ (n,) -> (...)``."""
    a, b = np.asarray(a), np.asarray(b)
    if b.ndim == 1:
        if a.shape[-1] != b.shape[0]:
            raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not align")
        out = a[..., 0] * b[0]
        for k in range(1, b.shape[0]):
            out = out + a[..., k] * b[k]
        return out
    if a.ndim == 1:
        return matmul(a[None, :], b)[..., 0, :]
    if a.shape[-1] != b.shape[-2]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not align")
    out = a[..., :, 0:1] * b[..., 0:1, :]
    for k in range(1, a.shape[-1]):
        out = out + a[..., :, k:k + 1] * b[..., k:k + 1, :]
    return out


def dot(u, v) -> float:
    """The dot product of two vectors, summed in order."""
    return float(matmul(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)))


def norm(v) -> float:
    """The Euclidean length of a vector (``np.linalg.norm`` of a 1-D array, without BLAS)."""
    v = np.asarray(v, dtype=np.float64).ravel()
    return float(np.sqrt(dot(v, v)))


def inv3(m) -> np.ndarray:
    """The inverse of 3 × 3 matrices ``(..., 3, 3)`` by the adjugate (no LAPACK)."""
    m = np.asarray(m, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"inv3 takes (..., 3, 3) matrices, not {m.shape}")
    a, b, c = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    d, e, f = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    g, h, i = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    co = np.stack([
        np.stack([e * i - f * h, c * h - b * i, b * f - c * e], axis=-1),
        np.stack([f * g - d * i, a * i - c * g, c * d - a * f], axis=-1),
        np.stack([d * h - e * g, b * g - a * h, a * e - b * d], axis=-1),
    ], axis=-2)
    det = a * co[..., 0, 0] + b * co[..., 1, 0] + c * co[..., 2, 0]
    if np.any(det == 0):
        raise np.linalg.LinAlgError("inv3: singular matrix")
    return co / det[..., None, None]
