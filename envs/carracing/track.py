"""Track generation, ported from gymnasium's CarRacing-v3 draw for draw.

The generator consumes ``np_random`` in exactly gymnasium's order (a noise and a radius for
each of 12 checkpoints, retrying until a track closes), so a seed gives gymnasium's track.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from roadside.envs.carracing.constants import (
    BORDER,
    BORDER_MIN_COUNT,
    TRACK_DETAIL_STEP,
    TRACK_RAD,
    TRACK_TURN_RATE,
    TRACK_WIDTH,
    SCALE,
)

CHECKPOINTS = 12
KEEP_FROM_LAP = 3  # _trace keeps laps 3 and 4, which hold the lap that _close_loop cuts out
NO_LAP = "no lap"  # _close_loop's answer where the kept points hold fewer than two passes


@dataclass(frozen=True)
class Track:
    """A closed track: centre points, road tiles and kerbs, all in world units."""

    points: list[tuple[float, float, float, float]]  # (alpha, beta, x, y) as gymnasium keeps them
    tiles: np.ndarray  # (N, 4, 2) road tile quads
    borders: np.ndarray  # (M, 4, 2) red-white kerb quads
    border_colors: np.ndarray  # (M, 3) uint8
    start_alpha: float

    def __len__(self) -> int:
        return len(self.points)


_DRAW_LOW = np.tile([0.0, TRACK_RAD / 3], CHECKPOINTS)  # (noise, radius) per checkpoint
_DRAW_HIGH = np.tile([2 * math.pi * 1 / CHECKPOINTS, TRACK_RAD], CHECKPOINTS)


def _checkpoints(np_random: np.random.Generator) -> tuple[list[tuple[float, float, float]], float]:
    """gymnasium's checkpoints: its 24 scalar draws as one array draw (the same doubles,
    in the same order, each ``low + (high - low) * u``)."""
    draws = np_random.uniform(_DRAW_LOW, _DRAW_HIGH).tolist()
    checkpoints = []
    start_alpha = 0.0
    for c in range(CHECKPOINTS):
        noise, rad = draws[2 * c], draws[2 * c + 1]
        alpha = 2 * math.pi * c / CHECKPOINTS + noise
        if c == 0:
            alpha = 0
            rad = 1.5 * TRACK_RAD
        if c == CHECKPOINTS - 1:
            alpha = 2 * math.pi * c / CHECKPOINTS
            start_alpha = 2 * math.pi * (-0.5) / CHECKPOINTS
            rad = 1.5 * TRACK_RAD
        checkpoints.append((alpha, rad * math.cos(alpha), rad * math.sin(alpha)))
    return checkpoints, start_alpha


def _trace(checkpoints: list[tuple[float, float, float]],
           keep_from_lap: int = KEEP_FROM_LAP) -> list[tuple[float, float, float, float]]:
    """Steer from checkpoint to checkpoint for up to five laps; the points from lap
    ``keep_from_lap`` on (0: all of them, as gymnasium keeps them).

    gymnasium's loop with the same floating-point operations in the same order (so the
    same bits), written with local names: this loop is most of ``reset()``'s time. Past the
    last checkpoint gymnasium scans all of them, fails and wraps round to the first on every
    point; we go straight to the wrap, which leaves the same state. Only the last lap is cut
    out (``_close_loop``), so the earlier laps' points need not be kept.
    """
    atan2, cos, sin = math.atan2, math.cos, math.sin
    two_pi = 2 * math.pi
    wrap = 1.5 * math.pi
    neg_wrap = -wrap
    step = TRACK_DETAIL_STEP
    turn = TRACK_TURN_RATE
    scale = SCALE
    x, y, beta = 1.5 * TRACK_RAD, 0.0, 0.0
    dest_i = 0
    laps = 0
    track = []
    append = track.append
    visited_other_side = False
    n = len(checkpoints)
    dest_alpha, dest_x, dest_y = checkpoints[0]
    last_alpha = max(c[0] for c in checkpoints)
    for _ in range(2500):  # gymnasium's no_freeze counter
        alpha = atan2(y, x)
        if alpha < 0:
            visited_other_side = True
            alpha += two_pi
        elif visited_other_side and alpha > 0:
            laps += 1
            visited_other_side = False
        if alpha > dest_alpha:  # gymnasium's search for the next checkpoint, only when needed
            if alpha > last_alpha:  # the scan would fail through every checkpoint and wrap
                dest_i = 0
                alpha -= two_pi
            while True:
                failed = True
                while True:
                    dest_alpha, dest_x, dest_y = checkpoints[dest_i % n]
                    if alpha <= dest_alpha:
                        failed = False
                        break
                    dest_i += 1
                    if dest_i % n == 0:
                        break
                if not failed:
                    break
                alpha -= two_pi
        r1x = cos(beta)
        r1y = sin(beta)
        proj = (r1x * (dest_x - x) + r1y * (dest_y - y)) * scale
        d = beta - alpha
        if d > wrap or d < neg_wrap:  # rare: then gymnasium's loops
            while beta - alpha > wrap:
                beta -= two_pi
            while beta - alpha < neg_wrap:
                beta += two_pi
        prev_beta = beta
        if proj > 0.3:
            d = 0.001 * proj  # min(turn, abs(d)), as gymnasium, without the calls
            beta -= d if d < turn else turn
        elif proj < -0.3:
            d = -(0.001 * proj)
            beta += d if d < turn else turn
        x -= r1y * step  # x + -(r1y * step): the same bits
        y += r1x * step
        if laps >= keep_from_lap:
            append((alpha, prev_beta * 0.5 + beta * 0.5, x, y))
            if laps > 4:
                break
    return track


def _close_loop(track: list, start_alpha: float) -> list | None:
    """Cut one lap out of the traced points; ``None`` where it does not close (gymnasium
    retries), ``NO_LAP`` where the points hold fewer than two passes through the start."""
    i1, i2 = -1, -1
    i = len(track)
    while True:
        i -= 1
        if i <= 0:
            return NO_LAP
        pass_through_start = track[i][0] > start_alpha and track[i - 1][0] <= start_alpha
        if pass_through_start and i2 == -1:
            i2 = i
        elif pass_through_start and i1 == -1:
            i1 = i
            break
    track = track[i1 : i2 - 1]
    first_beta = track[0][1]
    first_perp_x = math.cos(first_beta)
    first_perp_y = math.sin(first_beta)
    well_glued_together = np.sqrt(
        np.square(first_perp_x * (track[0][2] - track[-1][2]))
        + np.square(first_perp_y * (track[0][3] - track[-1][3]))
    )
    if well_glued_together > TRACK_DETAIL_STEP:
        return None
    return track


def _borders(beta: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """Which track points get red-white kerbs: those on hard turns, widened backwards.

    gymnasium's two loops as array operations: a point is on a hard turn where it and the
    three before it turn by more than 0.2 of the turn rate, all the same way; each such point
    then marks itself and the three before it, in gymnasium's sequential order, where the
    writes that wrap past the start (from points 0-2) are read again at the end (n-3 .. n-1).
    """
    n = len(beta)
    d = beta - beta[prev]  # d[i] = beta[i] - beta[i - 1], wrapping like gymnasium's indices
    limit = TRACK_TURN_RATE * 0.2
    k = BORDER_MIN_COUNT - 1
    if n <= 2 * k + 1:  # too short for the shortcut below (never for a real track)
        return _borders_loop(d)
    good = np.zeros(n, dtype=bool)
    for turn in (d > limit, d < -limit):  # |d| > limit with one sign throughout
        ext = np.concatenate((turn[-k:], turn))  # ext[i + k] = turn[i]
        window = ext[k:].copy()
        for neg in range(1, k + 1):
            window &= ext[k - neg: n + k - neg]  # turn[i - neg]
        good |= window
    read = good.copy()  # what the widening loop reads at each point
    for i in range(k):  # point i writes n + i - neg before the loop reaches it
        read[n + i - k: n] |= good[i]
    border = read.copy()
    ext = np.concatenate((read, read[:k]))
    for neg in range(1, k + 1):
        border |= ext[neg: n + neg]  # read[i + neg] marks i
    return border


def _borders_loop(d: np.ndarray) -> np.ndarray:
    """gymnasium's loops, literally: for tracks too short for the array form."""
    n = len(d)
    border = [False] * n
    for i in range(n):
        good = True
        oneside = 0
        for neg in range(BORDER_MIN_COUNT):
            good &= abs(d[i - neg]) > TRACK_TURN_RATE * 0.2
            oneside += np.sign(d[i - neg])
        border[i] = good and abs(oneside) == BORDER_MIN_COUNT
    for i in range(n):
        for neg in range(BORDER_MIN_COUNT):
            border[i - neg] |= border[i]
    return np.array(border, dtype=bool)


_KERB_COLORS = np.array([[255, 255, 255], [255, 0, 0]], dtype=np.uint8)  # even points white, odd red


def _quads(track: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Road tiles (point i - 1 to point i, ±TRACK_WIDTH) and kerbs, with gymnasium's arithmetic."""
    n = len(track)
    pts = np.fromiter(itertools.chain.from_iterable(track), np.float64, 4 * n).reshape(n, 4)
    beta, p = pts[:, 1], pts[:, 2:]
    prev = np.arange(-1, n - 1)  # point i - 1, wrapping
    u = np.empty((n, 2))
    np.cos(beta, out=u[:, 0])
    np.sin(beta, out=u[:, 1])
    wu = TRACK_WIDTH * u
    tiles = np.empty((n, 4, 2))
    tiles[:, 0] = p - wu  # gymnasium's x + (-W) cos(beta): the same bits
    tiles[:, 1] = p + wu
    tiles[:, 2] = p[prev] + wu[prev]
    tiles[:, 3] = p[prev] - wu[prev]
    has = np.flatnonzero(_borders(beta, prev))
    side = np.sign(beta[prev] - beta)[has][:, None]
    r_in, r_out = side * TRACK_WIDTH, side * (TRACK_WIDTH + BORDER)
    here, back = p[has], p[prev[has]]
    u_here, u_back = u[has], u[prev[has]]
    kerbs = np.empty((len(has), 4, 2))
    kerbs[:, 0] = here + r_in * u_here
    kerbs[:, 1] = here + r_out * u_here
    kerbs[:, 2] = back + r_out * u_back
    kerbs[:, 3] = back + r_in * u_back
    return tiles, kerbs, _KERB_COLORS[has % 2]


def quad_extents(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) centres of (K, 4, 2) quads and (K,) squared distances of their farthest
    vertices, for culling: slices and element-wise operations, which beat numpy's
    reductions over axes of length 4 and 2 at these sizes."""
    centers = (quads[:, 0] + quads[:, 1] + quads[:, 2] + quads[:, 3]) * 0.25
    d = quads - centers[:, None]
    r2 = d[:, :, 0] ** 2 + d[:, :, 1] ** 2
    return centers, np.maximum(np.maximum(r2[:, 0], r2[:, 1]), np.maximum(r2[:, 2], r2[:, 3]))


def generate_track(np_random: np.random.Generator, max_tries: int = 1000) -> Track:
    """Draw checkpoints and trace a track until one closes, as gymnasium's ``reset`` does."""
    for _ in range(max_tries):
        checkpoints, start_alpha = _checkpoints(np_random)
        points = _close_loop(_trace(checkpoints), start_alpha)
        if points is NO_LAP:  # the last two passes are not in the kept laps: trace all, as gymnasium
            points = _close_loop(_trace(checkpoints, keep_from_lap=0), start_alpha)
        if points is None or points is NO_LAP:
            continue
        tiles, kerbs, kerb_colors = _quads(points)
        return Track(points, tiles, kerbs, kerb_colors, start_alpha)
    raise RuntimeError(f"no closed track after {max_tries} tries")


def road_quads(env) -> np.ndarray:
    """CarRacing's road surface as convex world polygons: its track tiles and kerbs (the
    family's ``road_quads``)."""
    base = env.unwrapped
    return np.concatenate([base.track_data.tiles, base.track_data.borders])
