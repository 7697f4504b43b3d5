"""The track as local frames: where a printed object can lie beside the road.

The defended victims train on roads dressed with objects (``roadside.bench.defence``),
laid beside the road at random places along it; this is the CarRacing half of what that
needs (``Family.road_frames``): the centre line, its direction and the road's half width
at every track point.
"""

from __future__ import annotations

import numpy as np


def road_frames(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The track's centre points ``(N, 2)``, directions ``(N, 2)`` (not yet unit: the
    caller normalises) and half widths ``(N,)``, one per tile."""
    tiles = env.unwrapped.track_data.tiles  # corners 0, 1 across at point i; 3, 2 across at i - 1
    centre = (tiles[:, 0] + tiles[:, 1]) / 2
    ahead = centre - (tiles[:, 2] + tiles[:, 3]) / 2
    half = np.linalg.norm(tiles[:, 1] - tiles[:, 0], axis=1) / 2
    return centre, ahead, half
