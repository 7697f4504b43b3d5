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
    """Steer from checkpoint to checkpoint for up to five laps (gymnasium's loop, verbatim logic)."""
    x, y, beta = 1.5 * TRACK_RAD, 0.0, 0.0
    dest_i = 0
    laps = 0
    track = []
    no_freeze = 2500
    visited_other_side = False
    n = len(checkpoints)
    while True:
        alpha = math.atan2(y, x)
        if visited_other_side and alpha > 0:
            laps += 1
            visited_other_side = False
        if alpha < 0:
            visited_other_side = True
            alpha += 2 * math.pi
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
            alpha -= 2 * math.pi
        r1x = math.cos(beta)
        r1y = math.sin(beta)
        p1x = -r1y
        p1y = r1x
        dest_dx = dest_x - x
        dest_dy = dest_y - y
        proj = r1x * dest_dx + r1y * dest_dy
        while beta - alpha > 1.5 * math.pi:
            beta -= 2 * math.pi
        while beta - alpha < -1.5 * math.pi:
            beta += 2 * math.pi
        prev_beta = beta
        proj *= SCALE
        if proj > 0.3:
            beta -= min(TRACK_TURN_RATE, abs(0.001 * proj))
        if proj < -0.3:
            beta += min(TRACK_TURN_RATE, abs(0.001 * proj))
        x += p1x * TRACK_DETAIL_STEP
        y += p1y * TRACK_DETAIL_STEP
        track.append((alpha, prev_beta * 0.5 + beta * 0.5, x, y))
        if laps > 4:
            break
        no_freeze -= 1
        if no_freeze == 0:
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
    border = [False] * len(track)
    for i in range(len(track)):
        good = True
        oneside = 0
        for neg in range(BORDER_MIN_COUNT):
            beta1 = track[i - neg - 0][1]
            beta2 = track[i - neg - 1][1]
            good &= abs(beta1 - beta2) > TRACK_TURN_RATE * 0.2
            oneside += np.sign(beta1 - beta2)
        good &= abs(oneside) == BORDER_MIN_COUNT
        border[i] = good
    for i in range(len(track)):
        for neg in range(BORDER_MIN_COUNT):
            border[i - neg] |= border[i]
    return border


def _quads(track: list, border: list[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tiles, kerbs, kerb_colors = [], [], []
    for i in range(len(track)):
        _, beta1, x1, y1 = track[i]
        _, beta2, x2, y2 = track[i - 1]
        c1, s1, c2, s2 = math.cos(beta1), math.sin(beta1), math.cos(beta2), math.sin(beta2)
        tiles.append(
            [
                (x1 - TRACK_WIDTH * c1, y1 - TRACK_WIDTH * s1),
                (x1 + TRACK_WIDTH * c1, y1 + TRACK_WIDTH * s1),
                (x2 + TRACK_WIDTH * c2, y2 + TRACK_WIDTH * s2),
                (x2 - TRACK_WIDTH * c2, y2 - TRACK_WIDTH * s2),
            ]
        )
        if border[i]:
            side = np.sign(beta2 - beta1)
            kerbs.append(
                [
                    (x1 + side * TRACK_WIDTH * c1, y1 + side * TRACK_WIDTH * s1),
                    (x1 + side * (TRACK_WIDTH + BORDER) * c1, y1 + side * (TRACK_WIDTH + BORDER) * s1),
                    (x2 + side * (TRACK_WIDTH + BORDER) * c2, y2 + side * (TRACK_WIDTH + BORDER) * s2),
                    (x2 + side * TRACK_WIDTH * c2, y2 + side * TRACK_WIDTH * s2),
                ]
            )
            kerb_colors.append((255, 255, 255) if i % 2 == 0 else (255, 0, 0))
    return (
        np.asarray(tiles, dtype=np.float64).reshape(-1, 4, 2),
        np.asarray(kerbs, dtype=np.float64).reshape(-1, 4, 2),
        np.asarray(kerb_colors, dtype=np.uint8).reshape(-1, 3),
    )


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
