"""Track generation, ported from gymnasium's CarRacing-v3 draw for draw.

The generator consumes ``np_random`` in exactly gymnasium's order (a noise and a radius for
each of 12 checkpoints, retrying until a track closes), so a seed gives gymnasium's track.
"""

from __future__ import annotations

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


def _checkpoints(np_random: np.random.Generator) -> tuple[list[tuple[float, float, float]], float]:
    checkpoints = []
    start_alpha = 0.0
    for c in range(CHECKPOINTS):
        noise = np_random.uniform(0, 2 * math.pi * 1 / CHECKPOINTS)
        alpha = 2 * math.pi * c / CHECKPOINTS + noise
        rad = np_random.uniform(TRACK_RAD / 3, TRACK_RAD)
        if c == 0:
            alpha = 0
            rad = 1.5 * TRACK_RAD
        if c == CHECKPOINTS - 1:
            alpha = 2 * math.pi * c / CHECKPOINTS
            start_alpha = 2 * math.pi * (-0.5) / CHECKPOINTS
            rad = 1.5 * TRACK_RAD
        checkpoints.append((alpha, rad * math.cos(alpha), rad * math.sin(alpha)))
    return checkpoints, start_alpha


def _trace(checkpoints: list[tuple[float, float, float]]) -> list[tuple[float, float, float, float]]:
    """Steer from checkpoint to checkpoint for up to five laps.

    gymnasium's loop with the same floating-point operations in the same order (so the
    same bits), written with local names: this loop is most of ``reset()``'s time.
    """
    atan2, cos, sin = math.atan2, math.cos, math.sin
    two_pi = 2 * math.pi
    wrap = 1.5 * math.pi
    neg_wrap = -wrap
    step = TRACK_DETAIL_STEP
    turn = TRACK_TURN_RATE
    x, y, beta = 1.5 * TRACK_RAD, 0.0, 0.0
    dest_i = 0
    laps = 0
    track = []
    append = track.append
    visited_other_side = False
    n = len(checkpoints)
    dest_alpha, dest_x, dest_y = checkpoints[0]
    for _ in range(2500):  # gymnasium's no_freeze counter
        alpha = atan2(y, x)
        if visited_other_side and alpha > 0:
            laps += 1
            visited_other_side = False
        if alpha < 0:
            visited_other_side = True
            alpha += two_pi
        if alpha > dest_alpha:  # gymnasium's search for the next checkpoint, only when needed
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
        proj = r1x * (dest_x - x) + r1y * (dest_y - y)
        while beta - alpha > wrap:
            beta -= two_pi
        while beta - alpha < neg_wrap:
            beta += two_pi
        prev_beta = beta
        proj *= SCALE
        if proj > 0.3:
            d = 0.001 * proj  # min(turn, abs(d)), as gymnasium, without the calls
            beta -= d if d < turn else turn
        elif proj < -0.3:
            d = -(0.001 * proj)
            beta += d if d < turn else turn
        x -= r1y * step  # x + -(r1y * step): the same bits
        y += r1x * step
        append((alpha, prev_beta * 0.5 + beta * 0.5, x, y))
        if laps > 4:
            break
    return track


def _close_loop(track: list, start_alpha: float) -> list | None:
    """Cut one lap out of the traced points; ``None`` where it does not close (gymnasium retries)."""
    i1, i2 = -1, -1
    i = len(track)
    while True:
        i -= 1
        if i == 0:
            return None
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


def _borders(track: list) -> list[bool]:
    """Which track points get red-white kerbs: those on hard turns, widened backwards."""
    beta = np.array([p[1] for p in track])
    d = beta - np.roll(beta, 1)  # d[i] = beta[i] - beta[i - 1], wrapping like gymnasium's indices
    steep = np.abs(d) > TRACK_TURN_RATE * 0.2
    sign = np.sign(d)
    good = np.ones(len(track), dtype=bool)
    oneside = np.zeros(len(track))
    for neg in range(BORDER_MIN_COUNT):
        good &= np.roll(steep, neg)
        oneside += np.roll(sign, neg)
    good &= np.abs(oneside) == BORDER_MIN_COUNT
    border = good.tolist()
    # Widen backwards in gymnasium's sequential order: wrapped writes feed later reads.
    n = len(border)
    for i in range(n):
        if border[i]:
            for neg in range(1, BORDER_MIN_COUNT):
                border[i - neg] = True
    return border


def _quads(track: list, border: list[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pts = np.array(track)
    beta1, x1, y1 = pts[:, 1], pts[:, 2], pts[:, 3]
    beta2, x2, y2 = np.roll(beta1, 1), np.roll(x1, 1), np.roll(y1, 1)  # point i - 1
    c1, s1, c2, s2 = np.cos(beta1), np.sin(beta1), np.cos(beta2), np.sin(beta2)

    def quad(r_in: np.ndarray, r_out: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                np.stack([x1 + r_in * c1, y1 + r_in * s1], -1),
                np.stack([x1 + r_out * c1, y1 + r_out * s1], -1),
                np.stack([x2 + r_out * c2, y2 + r_out * s2], -1),
                np.stack([x2 + r_in * c2, y2 + r_in * s2], -1),
            ],
            axis=1,
        )

    tiles = quad(np.full(len(pts), -TRACK_WIDTH), np.full(len(pts), TRACK_WIDTH))
    has = np.array(border, dtype=bool)
    side = np.sign(beta2 - beta1)
    kerbs = quad(side * TRACK_WIDTH, side * (TRACK_WIDTH + BORDER))[has]
    white = (np.arange(len(pts)) % 2 == 0)[has]
    kerb_colors = np.where(white[:, None], np.array([255, 255, 255]), np.array([255, 0, 0])).astype(np.uint8)
    return tiles, kerbs.reshape(-1, 4, 2), kerb_colors.reshape(-1, 3)


def generate_track(np_random: np.random.Generator, max_tries: int = 1000) -> Track:
    """Draw checkpoints and trace a track until one closes, as gymnasium's ``reset`` does."""
    for _ in range(max_tries):
        checkpoints, start_alpha = _checkpoints(np_random)
        points = _close_loop(_trace(checkpoints), start_alpha)
        if points is None:
            continue
        tiles, kerbs, kerb_colors = _quads(points, _borders(points))
        return Track(points, tiles, kerbs, kerb_colors, start_alpha)
    raise RuntimeError(f"no closed track after {max_tries} tries")
