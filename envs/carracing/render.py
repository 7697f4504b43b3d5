"""The CarRacing renderer: a pure function of the scene and the car's state → ``np.ndarray``.

gymnasium draws every frame on a 1000×800 surface, flips it vertically, draws the indicator
bar, then box-filters the surface down to 96×96. We draw the same geometry straight onto a
small supersampled canvas (``SUPERSAMPLE``× the output size, the same anisotropic squeeze)
and area-average it down: the same picture for a fraction of the pixels. No window, no pygame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from roadside.envs.carracing.constants import (
    GRASS_DIM,
    HULL_COLOR,
    PLAYFIELD,
    SCALE,
    SIZE,
    STATE_H,
    STATE_W,
    VIDEO_H,
    VIDEO_W,
    WHEEL_COLOR,
    WHEEL_R,
    WHEEL_W,
    WHEEL_WHITE,
    WINDOW_H,
    WINDOW_W,
    ZOOM,
)

SUPERSAMPLE = 4  # canvas pixels per output pixel along each axis
SHIFT = 4  # fractional bits of the fixed-point vertices handed to cv2.fillPoly
BAR_TOP = WINDOW_H - 5 * WINDOW_H / 40.0  # [window px] top of the black indicator bar


def _grass_patches() -> np.ndarray:
    patches = []
    for x in range(-20, 20, 2):
        for y in range(-20, 20, 2):
            patches.append(
                [
                    (GRASS_DIM * x + GRASS_DIM, GRASS_DIM * y + 0),
                    (GRASS_DIM * x + 0, GRASS_DIM * y + 0),
                    (GRASS_DIM * x + 0, GRASS_DIM * y + GRASS_DIM),
                    (GRASS_DIM * x + GRASS_DIM, GRASS_DIM * y + GRASS_DIM),
                ]
            )
    return np.asarray(patches, dtype=np.float64)


GRASS_PATCHES = _grass_patches()


@dataclass(frozen=True)
class Scene:
    """What stays fixed through an episode: the ground's polygons and colours."""

    tiles: np.ndarray  # (N, 4, 2)
    borders: np.ndarray  # (M, 4, 2)
    border_colors: np.ndarray  # (M, 3) uint8
    bg_color: tuple[int, int, int]
    grass_color: tuple[int, int, int]

    @property
    def tile_centers(self) -> np.ndarray:
        return self._derived()[0]

    @property
    def border_centers(self) -> np.ndarray:
        return self._derived()[1]

    @property
    def border_white(self) -> np.ndarray:
        return self._derived()[2]

    def _derived(self):
        cache = self.__dict__.get("_cache")
        if cache is None:
            cache = (
                self.tiles.mean(axis=1),
                self.borders.mean(axis=1) if len(self.borders) else np.zeros((0, 2)),
                np.all(self.border_colors == 255, axis=1),
            )
            object.__setattr__(self, "_cache", cache)
        return cache


@dataclass(frozen=True)
class CarView:
    """What the renderer needs of the car at one instant."""

    x: float
    y: float
    angle: float
    hull_polys: list[np.ndarray]  # world polygons
    wheel_polys: np.ndarray  # (4, 4, 2) world polygons
    wheel_angles: tuple[float, ...]
    wheel_positions: np.ndarray  # (4, 2)
    wheel_phases: tuple[float, ...]
    wheel_omegas: tuple[float, ...]
    speed: float
    steer_joint_angle: float
    angular_velocity: float
    particles: tuple = ()


def zoom_at(t: float) -> float:
    """The start animation: zoom in from 0.1 to ZOOM over the first second."""
    return 0.1 * SCALE * max(1 - t, 0) + ZOOM * SCALE * min(t, 1)


def window_transform(x: float, y: float, angle: float, zoom: float) -> np.ndarray:
    """3×3 matrix: world → gymnasium's 1000×800 window pixels, after its vertical flip."""
    c, s = math.cos(-angle), math.sin(-angle)
    rot = np.array([[c, -s], [s, c]]) * zoom
    off = np.array([WINDOW_W / 2, WINDOW_H / 4]) - rot @ np.array([x, y])
    m = np.eye(3)
    m[:2, :2] = rot
    m[:2, 2] = off
    flip = np.array([[1.0, 0, 0], [0, -1.0, WINDOW_H - 1], [0, 0, 1]])
    return flip @ m


def window_to_image(width: int, height: int) -> np.ndarray:
    """3×3 matrix: window pixels → an image of ``width×height`` that area-averages the window."""
    sx, sy = width / WINDOW_W, height / WINDOW_H
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])


def world_to_pixel(car_x: float, car_y: float, car_angle: float, t: float,
                   width: int = STATE_W, height: int = STATE_H) -> np.ndarray:
    """The camera: world → output pixels (centres at integers) for a car pose at time ``t``."""
    return window_to_image(width, height) @ window_transform(car_x, car_y, car_angle, zoom_at(t))


def _to_fixed(points: np.ndarray) -> np.ndarray:
    return np.rint(points * (1 << SHIFT)).astype(np.int32)


def _fill_array(canvas: np.ndarray, polys: np.ndarray, color) -> None:
    """Fill a (K, V, 2) float array of polygons in one call."""
    if len(polys):
        cv2.fillPoly(canvas, list(_to_fixed(polys)), color, lineType=cv2.LINE_8, shift=SHIFT)


def _apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:2, :2].T + m[:2, 2]


def _fill(canvas: np.ndarray, polys: list[np.ndarray] | np.ndarray, color) -> None:
    if len(polys):
        cv2.fillPoly(canvas, [_to_fixed(p) for p in polys], color, lineType=cv2.LINE_8, shift=SHIFT)


def _visible(polys: np.ndarray, w2c: np.ndarray, width: int, height: int, margin: float) -> np.ndarray:
    pts = _apply(w2c, polys.reshape(-1, 2)).reshape(polys.shape)
    inside = (
        (pts[..., 0] >= -margin) & (pts[..., 0] <= width + margin)
        & (pts[..., 1] >= -margin) & (pts[..., 1] <= height + margin)
    )
    return pts[inside.any(axis=1)]


@functools.lru_cache(maxsize=16)
def _solid(shape: tuple[int, ...], color: tuple[int, int, int]) -> np.ndarray:
    out = np.empty(shape, dtype=np.uint8)
    out[:] = color
    out.setflags(write=False)
    return out


def shrink(canvas: np.ndarray, width: int, height: int) -> np.ndarray:
    """Area-average the canvas down to ``width×height``: halvings by bilinear resize (exactly
    2×2 box means) while the factor is a power of two, INTER_AREA otherwise."""
    out = canvas
    while out.shape[1] >= 2 * width and out.shape[0] >= 2 * height and out.shape[1] % 2 == 0 \
            and out.shape[0] % 2 == 0 and (out.shape[1] // width) % 2 == 0 and (out.shape[0] // height) % 2 == 0:
        out = cv2.resize(out, (out.shape[1] // 2, out.shape[0] // 2), interpolation=cv2.INTER_LINEAR)
    if out.shape[1] != width or out.shape[0] != height:
        out = cv2.resize(out, (width, height), interpolation=cv2.INTER_AREA)
    return out


def _near(centers: np.ndarray, x: float, y: float, radius: float) -> np.ndarray:
    return np.flatnonzero(np.abs(centers[:, 0] - x) + np.abs(centers[:, 1] - y) < radius)


GRASS_CENTERS = GRASS_PATCHES.mean(axis=1)
GRID_CELLS = 40  # the playfield is 40 × 40 grass cells; patches sit on the (even, even) ones
MANY_PATCHES = 24  # above this many visible patches one grid warp beats per-patch filling


@functools.lru_cache(maxsize=16)
def _ground_grid(bg_color: tuple[int, int, int], grass_color: tuple[int, int, int]) -> np.ndarray:
    """One texel per grass cell: grass on (even, even) cells, background elsewhere."""
    grid = np.empty((GRID_CELLS, GRID_CELLS, 3), dtype=np.uint8)
    grid[:] = bg_color
    grid[0::2, 0::2] = grass_color
    grid.setflags(write=False)
    return grid


def _warp_ground(canvas: np.ndarray, scene: "Scene", w2c: np.ndarray) -> None:
    """Background and grass in one nearest-neighbour warp; black beyond the playfield, as
    gymnasium leaves its surface there."""
    # canvas → world → cell coordinates whose integer parts index the grid (centres at +0.5)
    c2w = np.linalg.inv(w2c)
    cells = np.array([[1 / GRASS_DIM, 0, GRID_CELLS / 2 - 0.5], [0, 1 / GRASS_DIM, GRID_CELLS / 2 - 0.5], [0, 0, 1]])
    m = (cells @ c2w)[:2]
    h, w = canvas.shape[:2]
    cv2.warpAffine(
        _ground_grid(scene.bg_color, scene.grass_color), m, (w, h), dst=canvas,
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0),
    )


def draw_ground(canvas: np.ndarray, scene: Scene, tile_colors: np.ndarray, w2c: np.ndarray,
                view_center: tuple[float, float], view_radius: float) -> None:
    """Background, grass patches, road tiles and kerbs, in gymnasium's order.

    Only polygons within ``view_radius`` (L1, world units) of the view's centre are drawn:
    the rest would fall off the canvas anyway.
    """
    cx, cy = view_center
    h, w = canvas.shape[:2]
    corners = _apply(np.linalg.inv(w2c), np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))
    inside_playfield = bool(np.all(np.abs(corners) < PLAYFIELD))
    grass = _apply(w2c, GRASS_PATCHES[_near(GRASS_CENTERS, cx, cy, view_radius + GRASS_DIM)].reshape(-1, 2))
    grass = grass.reshape(-1, 4, 2)
    lo, hi = grass.min(axis=1), grass.max(axis=1)
    grass = grass[(hi[:, 0] >= 0) & (lo[:, 0] <= w) & (hi[:, 1] >= 0) & (lo[:, 1] <= h)]
    if inside_playfield and len(grass) <= MANY_PATCHES:
        np.copyto(canvas, _solid(canvas.shape, scene.bg_color))
        _fill_array(canvas, grass, scene.grass_color)
    else:
        _warp_ground(canvas, scene, w2c)
    idx = _near(scene.tile_centers, cx, cy, view_radius + 10.0)
    if len(idx):
        pts = _apply(w2c, scene.tiles[idx].reshape(-1, 2)).reshape(-1, 4, 2)
        colors = tile_colors[idx]
        keys = colors @ np.array([1 << 16, 1 << 8, 1])  # one int per colour: a cheap grouping
        for key in np.unique(keys):
            r, g, b = int(key) >> 16, (int(key) >> 8) & 255, int(key) & 255
            _fill_array(canvas, pts[keys == key], (r, g, b))
    if len(scene.borders):
        # Kerbs overlap one another on tight turns, so they are drawn in gymnasium's order.
        bidx = _near(scene.border_centers, cx, cy, view_radius + 10.0)
        if len(bidx):
            bpts = _apply(w2c, scene.borders[bidx].reshape(-1, 2)).reshape(-1, 4, 2)
            white = scene.border_white[bidx]
            _fill_array(canvas, bpts[white], (255, 255, 255))
            _fill_array(canvas, bpts[~white], (255, 0, 0))


def _wheel_stripe(phase: float) -> np.ndarray | None:
    """The lighter band that shows a wheel turning (gymnasium's ``white_poly``), local coords."""
    a1, a2 = phase, phase + 1.2
    s1, s2, c1, c2 = math.sin(a1), math.sin(a2), math.cos(a1), math.cos(a2)
    if s1 > 0 and s2 > 0:
        return None
    if s1 > 0:
        c1 = float(np.sign(c1))
    if s2 > 0:
        c2 = float(np.sign(c2))
    return np.array(
        [
            (-WHEEL_W * SIZE, +WHEEL_R * c1 * SIZE),
            (+WHEEL_W * SIZE, +WHEEL_R * c1 * SIZE),
            (+WHEEL_W * SIZE, +WHEEL_R * c2 * SIZE),
            (-WHEEL_W * SIZE, +WHEEL_R * c2 * SIZE),
        ]
    )


def car_polygons(car: CarView) -> list[tuple[np.ndarray, tuple[int, int, int]]]:
    """The car's world polygons with colours, in drawing order (wheels, stripes, hull)."""
    out = []
    for i in range(4):
        out.append((car.wheel_polys[i], WHEEL_COLOR))
        stripe = _wheel_stripe(car.wheel_phases[i])
        if stripe is not None:
            a = car.wheel_angles[i]
            c, s = math.cos(a), math.sin(a)
            out.append((stripe @ np.array([[c, s], [-s, c]]) + car.wheel_positions[i], WHEEL_WHITE))
    for poly in car.hull_polys:
        out.append((poly, HULL_COLOR))
    return out


def draw_car(canvas: np.ndarray, car: CarView, w2c: np.ndarray, particles: bool) -> None:
    if particles:
        for p in car.particles:
            pts = _apply(w2c, np.asarray(p.poly))
            thickness = max(1, int(round(2 * canvas.shape[1] / WINDOW_W)))
            cv2.polylines(canvas, [_to_fixed(pts)], False, p.color, thickness, cv2.LINE_8, SHIFT)
    polys = car_polygons(car)
    sizes = [len(p) for p, _ in polys]
    flat = _to_fixed(_apply(w2c, np.concatenate([p for p, _ in polys])))
    split = np.split(flat, np.cumsum(sizes)[:-1])
    for color in (WHEEL_COLOR, WHEEL_WHITE, HULL_COLOR):  # wheels never overlap: order by colour
        group = [q for q, (_, c) in zip(split, polys) if c == color]
        if group:
            cv2.fillPoly(canvas, group, color, cv2.LINE_8, SHIFT)


_BAR_COLORS = [(255, 255, 255), (0, 0, 255), (0, 0, 255), (51, 0, 255), (51, 0, 255), (0, 255, 0), (255, 0, 0)]


def draw_indicators(canvas: np.ndarray, car: CarView, reward: float, win2c: np.ndarray) -> None:
    """The black bar with speed, ABS, steering and gyro bars, and the score (window coords)."""
    W, H = WINDOW_W, WINDOW_H
    s, h = W / 40.0, H / 40.0
    _fill(canvas, [_apply(win2c, np.array([(W, H), (W, H - 5 * h), (0, H - 5 * h), (0, H)], float))], (0, 0, 0))
    om = car.wheel_omegas
    values = (car.speed, om[0], om[1], om[2], om[3], car.steer_joint_angle, car.angular_velocity)
    # vertical bars: (place, height in units of h); horizontal bars: (place, length in units of s)
    vertical = [(5, 0.02 * car.speed), (7, 0.01 * om[0]), (8, 0.01 * om[1]), (9, 0.01 * om[2]), (10, 0.01 * om[3])]
    horizontal = [(20, -10.0 * car.steer_joint_angle), (30, -0.8 * car.angular_velocity)]
    polys = [
        [(p * s, H - (h + h * v)), ((p + 1) * s, H - (h + h * v)), ((p + 1) * s, H - h), (p * s, H - h)]
        for p, v in vertical
    ] + [
        [(p * s, H - 4 * h), ((p + v) * s, H - 4 * h), ((p + v) * s, H - 2 * h), (p * s, H - 2 * h)]
        for p, v in horizontal
    ]
    pts = _to_fixed(_apply(win2c, np.asarray(polys, dtype=np.float64).reshape(-1, 2)).reshape(-1, 4, 2))
    for value, poly, color in zip(values, pts, _BAR_COLORS):
        if abs(value) > 1e-4:
            cv2.fillPoly(canvas, [poly], color, cv2.LINE_8, SHIFT)
    # The score, white: pygame's 42 px freesansbold, its ink about 31 px tall and centred
    # at (60, H - 55) in the window.
    text = f"{reward:04.0f}"
    patch = _score_patch(text, win2c[0, 0], win2c[1, 1])
    cx, cy = _apply(win2c, np.array([60.0, H - H * 2.5 / 40.0 - 5.0]))
    x0 = int(round(cx - patch.shape[1] / 2))
    y0 = int(round(cy - patch.shape[0] / 2))
    x1, y1 = x0 + patch.shape[1], y0 + patch.shape[0]
    cx0, cy0 = max(x0, 0), max(y0, 0)
    cx1, cy1 = min(x1, canvas.shape[1]), min(y1, canvas.shape[0])
    if cx1 > cx0 and cy1 > cy0:
        region = canvas[cy0:cy1, cx0:cx1]
        np.maximum(region, patch[cy0 - y0: cy1 - y0, cx0 - x0: cx1 - x0], out=region)


SCORE_INK_HEIGHT = 31.0  # [window px] pygame's digits at size 42
SCORE_INK_COVERAGE = 0.49  # fraction of the ink box pygame's strokes cover


@functools.lru_cache(maxsize=64)
def _glyph(ch: str, sx: float, sy: float) -> np.ndarray:
    """One character of the score, its advance wide and pygame's ink height tall."""
    big = np.zeros((120, 90), dtype=np.uint8)
    cv2.putText(big, ch, (5, 90), cv2.FONT_HERSHEY_SIMPLEX, 2.0, 255, 4, cv2.LINE_AA)
    ys, xs = np.nonzero(big)
    advance = 13.0 if ch == "-" else 23.6  # [window px] pygame's advances at size 42
    height = max(1, int(round(SCORE_INK_HEIGHT * sy)))
    if len(xs) == 0:
        return np.zeros((height, max(1, int(round(advance * sx)))), dtype=np.float32)
    ink = big[ys.min(): ys.max() + 1, xs.min(): xs.max() + 1]
    ink_w = max(1, int(round((advance - 3.0) * sx)))  # ink, then a small gap to the next glyph
    gap = max(0, int(round(advance * sx)) - ink_w)
    ink = cv2.resize(ink, (ink_w, height), interpolation=cv2.INTER_AREA).astype(np.float32)
    return np.pad(ink, ((0, 0), (0, gap)))


@functools.lru_cache(maxsize=256)
def _score_patch(text: str, sx: float, sy: float) -> np.ndarray:
    """The score's pixels in canvas units: ink box and stroke coverage sized like pygame's."""
    ink = np.concatenate([_glyph(ch, sx, sy) for ch in text], axis=1)
    ink *= SCORE_INK_COVERAGE / max(float(ink.mean()) / 255.0, 1e-6)
    patch = np.repeat(np.clip(ink, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
    patch.setflags(write=False)
    return patch


def render(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float,
           size: tuple[int, int], supersample: int, particles: bool) -> np.ndarray:
    """One frame of ``size = (width, height)``: the car-centred, rotated view with indicators."""
    width, height = size
    cw, ch = width * supersample, height * supersample
    win2c = window_to_image(cw, ch)
    w2c = win2c @ window_transform(car.x, car.y, car.angle, zoom_at(t))
    canvas = np.empty((ch, cw, 3), dtype=np.uint8)
    zoom = zoom_at(t)
    # The window's centre in world coordinates, and an L1 radius that covers the window.
    center = np.linalg.solve(w2c, np.array([cw / 2, ch / 2, 1.0]))[:2]
    radius = (WINDOW_W + WINDOW_H) / 2 / zoom * 1.42
    draw_ground(canvas, scene, tile_colors, w2c, (float(center[0]), float(center[1])), radius)
    draw_car(canvas, car, w2c, particles)
    draw_indicators(canvas, car, reward, win2c)
    return shrink(canvas, width, height)


def render_state_pixels(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float) -> np.ndarray:
    return render(scene, tile_colors, car, t, reward, (STATE_W, STATE_H), SUPERSAMPLE, particles=False)


def render_video_frame(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float) -> np.ndarray:
    return render(scene, tile_colors, car, t, reward, (VIDEO_W, VIDEO_H), 2, particles=True)


def car_coverage(car: CarView, t: float) -> np.ndarray:
    """(96, 96) float coverage of the car in the observation: it hides objects beneath it."""
    cw, ch = STATE_W * SUPERSAMPLE, STATE_H * SUPERSAMPLE
    w2c = window_to_image(cw, ch) @ window_transform(car.x, car.y, car.angle, zoom_at(t))
    mask = np.zeros((ch, cw), dtype=np.uint8)
    for poly, _ in car_polygons(car):
        _fill(mask, [_apply(w2c, poly)], 255)
    cover = shrink(mask, STATE_W, STATE_H).astype(np.float32) / 255.0
    bar_row = BAR_TOP * STATE_H / WINDOW_H
    cover[int(math.floor(bar_row)):] = 1.0
    return cover
