"""The road as local frames: where a printed object can lie beside it.

The defended victims train on roads dressed with objects (``roadside.bench.defence``),
laid beside the road at random places along it; this is the highway half of what that
needs (``Family.road_frames``): the centre line, its direction and the road's half width,
sampled where the road polygons are.
"""

from __future__ import annotations

import numpy as np


def road_frames(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The road's centre points ``(N, 2)``, directions ``(N, 2)`` (not yet unit: the caller
    normalises) and half widths ``(N,)``, from its two outer edges."""
    sides = env.unwrapped.polygons.sides
    left, right = sides[0], sides[1]
    centre = (left + right) / 2
    ahead = np.gradient(centre, axis=0)
    half = np.linalg.norm(right - left, axis=1) / 2
    return centre, ahead, half
