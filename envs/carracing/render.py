"""The CarRacing renderer: a pure function of the scene and the car's state → ``np.ndarray``.

gymnasium draws every frame on a 1000×800 surface, flips it vertically, draws the indicator
bar, then box-filters the surface down to 96×96. We draw the same geometry straight onto a
small supersampled canvas (``SUPERSAMPLE``× the output size, the same anisotropic squeeze)
and area-average it down: the same picture for a fraction of the pixels. No window, no pygame.

A frame costs mostly fixed per-call overhead, not pixels, so the camera is six Python floats,
every layer is transformed in one numpy operation and filled with one ``cv2.fillPoly`` call
per colour, and what stays fixed through an episode is computed once in ``Scene``.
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
    HULL_POLYS,
    PLAYFIELD,
    SCALE,
    SIZE,
    STATE_H,
    STATE_W,
    TRACK_DETAIL_STEP,
    VIDEO_H,
    VIDEO_W,
    WHEEL_COLOR,
    WHEEL_POLY,
    WHEEL_R,
    WHEEL_W,
    WHEEL_WHITE,
    WINDOW_H,
    WINDOW_W,
    ZOOM,
)
from roadside.envs.carracing.track import quad_extents
from roadside.exact import matmul

SUPERSAMPLE = 4  # canvas pixels per output pixel along each axis
SHIFT = 4  # fractional bits of the fixed-point vertices handed to cv2.fillPoly
ONE = 1 << SHIFT
BAR_TOP = WINDOW_H - 5 * WINDOW_H / 40.0  # [window px] top of the black indicator bar
KERB_LAYER = 1 << 24  # added to kerbs' colour keys: sorted by key, kerbs come after tiles
FAR_TILE_PX = 1.0  # [output px] views where a tile is shorter draw the road in one fill
CULL_MARGIN = 8.0  # [world units] the view's centre may move this far before the near set is remade
CULL_SHRINK = 0.7  # the near set is remade when the view's radius falls below this fraction of its own


def _grass_grid() -> np.ndarray:
    """(20, 20, 4, 2) grass patches on the (even, even) cells, indexed [x cell // 2, y cell // 2]."""
    cells = range(-20, 20, 2)
    return np.asarray(
        [
            [
                [(GRASS_DIM * x + GRASS_DIM, GRASS_DIM * y), (GRASS_DIM * x, GRASS_DIM * y),
                 (GRASS_DIM * x, GRASS_DIM * y + GRASS_DIM), (GRASS_DIM * x + GRASS_DIM, GRASS_DIM * y + GRASS_DIM)]
                for y in cells
            ]
            for x in cells
        ],
        dtype=np.float64,
    )


GRASS_GRID = _grass_grid()


def _color_keys(colors: np.ndarray) -> np.ndarray:
    """One int per colour, ``r << 16 | g << 8 | b``: a cheap grouping key."""
    return np.asarray(colors, dtype=np.int64) @ _KEY_WEIGHTS


_KEY_WEIGHTS = np.array([1 << 16, 1 << 8, 1], dtype=np.int64)
_KEY_WEIGHTS.setflags(write=False)


@dataclass(frozen=True)
class Scene:
    """What stays fixed through an episode: the ground's polygons and colours."""

    tiles: np.ndarray  # (N, 4, 2)
    borders: np.ndarray  # (M, 4, 2)
    border_colors: np.ndarray  # (M, 3) uint8
    bg_color: tuple[int, int, int]
    grass_color: tuple[int, int, int]

    def __post_init__(self):
        n = len(self.tiles)
        borders = self.borders.reshape(-1, 4, 2)
        ground = np.empty((n + len(borders), 4, 3))  # homogeneous: tiles, then kerbs
        ground[:n, :, :2] = self.tiles
        ground[n:, :, :2] = borders
        ground[:, :, 2] = 1.0
        object.__setattr__(self, "ground", ground)
        centers, r2 = quad_extents(np.concatenate([self.tiles, borders]))
        object.__setattr__(self, "ground_centers", centers)
        object.__setattr__(self, "ground_reach", math.sqrt(r2.max()) if len(r2) else 0.0)  # farthest vertex
        keys = _color_keys(self.border_colors.reshape(-1, 3))
        object.__setattr__(self, "kerb_keys", keys + KERB_LAYER)
        groups = [((k >> 16, (k >> 8) & 255, k & 255), np.flatnonzero(keys == k)) for k in np.unique(keys).tolist()]
        object.__setattr__(self, "kerb_groups", groups)  # (colour, kerb indices)
        # The road's two edges as closed polylines (tile i spans track points i - 1 and i):
        # filled together (even-odd) they cover exactly the pixels the tiles cover.
        object.__setattr__(self, "road_edges", np.ascontiguousarray(ground[:n, :2].transpose(1, 0, 2)))
        object.__setattr__(self, "_near", None)  # see ``_near_ground``

    def _near_ground(self, cx: float, cy: float, view_radius: float) -> tuple:
        """The polygons that may lie within ``view_radius + ground_reach`` of ``(cx, cy)``: a
        superset, kept while the view's centre stays within ``CULL_MARGIN`` of where it was
        made and its radius does not grow, so that the exact test runs on a few dozen
        polygons instead of all of them. ``(anchor_x, anchor_y, radius, indices, centres,
        homogeneous polygons, number of tiles among them, kerbs' colour keys)``."""
        near = self._near
        if near is not None:
            dx, dy = cx - near[0], cy - near[1]
            if dx * dx + dy * dy <= CULL_MARGIN * CULL_MARGIN and CULL_SHRINK * near[2] <= view_radius <= near[2]:
                return near
        d = self.ground_centers - (cx, cy)
        reach = view_radius + self.ground_reach + CULL_MARGIN + 1.0  # 1.0: slack for rounding
        idx = np.flatnonzero(np.einsum("ij,ij->i", d, d) < reach * reach)
        n = len(self.tiles)
        n_tiles = int(np.searchsorted(idx, n))
        near = (cx, cy, view_radius, idx, np.ascontiguousarray(self.ground_centers[idx]), self.ground[idx],
                n_tiles, self.kerb_keys[idx[n_tiles:] - n])
        object.__setattr__(self, "_near", near)
        return near


@dataclass(frozen=True)
class CarView:
    """What the renderer needs of the car at one instant: body poses are (x, y, angle) of
    the bodies' origins; wheels in gymnasium's order (front left, front right, rear...)."""

    x: float
    y: float
    angle: float
    wheel_poses: tuple[tuple[float, float, float], ...]
    wheel_phases: tuple[float, ...]
    wheel_omegas: tuple[float, ...]
    speed: float
    steer_joint_angle: float
    angular_velocity: float
    particles: tuple = ()


# Cameras ---------------------------------------------------------------------------------
def zoom_at(t: float) -> float:
    """The start animation: zoom in from 0.1 to ZOOM over the first second."""
    return 0.1 * SCALE * max(1 - t, 0) + ZOOM * SCALE * min(t, 1)


def camera(x: float, y: float, angle: float, zoom: float, width: int, height: int) -> tuple[float, ...]:
    """World → pixels of a ``width×height`` image that area-averages gymnasium's window
    (centres at integers), as ``(a, b, c, d, e, f)``: X = a x + b y + c, Y = d x + e y + f."""
    co, si = math.cos(angle), math.sin(angle)
    # gymnasium: rotate by -angle, zoom, centre at (W/2, H/4), then flip vertically
    ox = WINDOW_W / 2 - zoom * (co * x + si * y)
    oy = WINDOW_H / 4 - zoom * (-si * x + co * y)
    sx, sy = width / WINDOW_W, height / WINDOW_H
    return (
        sx * zoom * co, sx * zoom * si, sx * ox + 0.5 * sx - 0.5,
        sy * zoom * si, -sy * zoom * co, sy * (WINDOW_H - 1 - oy) + 0.5 * sy - 0.5,
    )


def _matrix(cam: tuple[float, ...]) -> np.ndarray:
    a, b, c, d, e, f = cam
    return np.array([[a, b, c], [d, e, f], [0.0, 0.0, 1.0]])


def _unproject(cam: tuple[float, ...], px: float, py: float) -> tuple[float, float]:
    """Image point → world point: the camera's inverse."""
    a, b, c, d, e, f = cam
    det = a * e - b * d
    u, v = px - c, py - f
    return (e * u - b * v) / det, (a * v - d * u) / det


def window_to_image(width: int, height: int) -> np.ndarray:
    """3×3 matrix: window pixels → an image of ``width×height`` that area-averages the window."""
    sx, sy = width / WINDOW_W, height / WINDOW_H
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])


def world_to_pixel(car_x: float, car_y: float, car_angle: float, t: float,
                   width: int = STATE_W, height: int = STATE_H) -> np.ndarray:
    """The camera as a 3×3 matrix: world → output pixels for a car pose at time ``t``."""
    return _matrix(camera(car_x, car_y, car_angle, zoom_at(t), width, height))


def _fixed(cam: tuple[float, ...]) -> np.ndarray:
    """(3, 2): homogeneous world points @ this = fixed-point image points for cv2.fillPoly."""
    a, b, c, d, e, f = cam
    return np.array([[a, d], [b, e], [c, f]]) * ONE


def _to_int(points: np.ndarray) -> np.ndarray:
    return np.rint(points, out=points).astype(np.int32)


# Ground ----------------------------------------------------------------------------------
GRID_CELLS = 40  # the playfield is 40 × 40 grass cells; patches sit on the (even, even) cells
MANY_PATCHES = 24  # above this many candidate patches one grid warp beats per-patch filling


@functools.lru_cache(maxsize=16)
def _solid(shape: tuple[int, ...], color: tuple[int, int, int]) -> np.ndarray:
    out = np.empty(shape, dtype=np.uint8)
    out[:] = color
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _ground_grid(bg_color: tuple[int, int, int], grass_color: tuple[int, int, int]) -> np.ndarray:
    """One texel per grass cell: grass on (even, even) cells, background elsewhere."""
    grid = np.empty((GRID_CELLS, GRID_CELLS, 3), dtype=np.uint8)
    grid[:] = bg_color
    grid[0::2, 0::2] = grass_color
    grid.setflags(write=False)
    return grid


def _warp_ground(canvas: np.ndarray, scene: Scene, cam: tuple[float, ...]) -> None:
    """Background and grass in one nearest-neighbour warp; black beyond the playfield, as
    gymnasium leaves its surface there."""
    # canvas → world → cell coordinates whose integer parts index the grid (centres at +0.5)
    a, b, c, d, e, f = cam
    k = 1.0 / (GRASS_DIM * (a * e - b * d))  # the camera's inverse, scaled to cells
    half = GRID_CELLS / 2 - 0.5
    m = np.array([[e * k, -b * k, (b * f - c * e) * k + half], [-d * k, a * k, (c * d - a * f) * k + half]])
    h, w = canvas.shape[:2]
    cv2.warpAffine(
        _ground_grid(scene.bg_color, scene.grass_color), m, (w, h), dst=canvas,
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0),
    )


def _grass_range(lo: float, hi: float) -> tuple[int, int]:
    """Grid indices [i0, i1) of the patches overlapping world interval [lo, hi] on one axis."""
    i0 = max(0, math.ceil((lo / GRASS_DIM - 1 + 20) / 2))
    i1 = min(20, math.floor((hi / GRASS_DIM + 20) / 2) + 1)
    return i0, max(i0, i1)


def draw_ground(canvas: np.ndarray, scene: Scene, tile_colors: np.ndarray, cam: tuple[float, ...],
                view_center: tuple[float, float], view_radius: float, merge_road: bool = False) -> None:
    """Background, grass patches, road tiles and kerbs, in gymnasium's order.

    Only polygons whose centres lie within ``view_radius`` (world units) plus the largest
    polygon's reach of the view's centre are drawn: the rest would fall off the canvas.
    ``merge_road`` fills the whole road at once in its mean colour (see ``_draw_road``).
    """
    h, w = canvas.shape[:2]
    # the canvas's corners in world coordinates (``_unproject``, inlined)
    a, b, c, d, e, f = cam
    det = a * e - b * d
    xs, ys = [], []
    for px, py in ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h)):
        u, v = px - c, py - f
        xs.append((e * u - b * v) / det)
        ys.append((a * v - d * u) / det)
    inside_playfield = max(max(map(abs, xs)), max(map(abs, ys))) < PLAYFIELD
    i0, i1 = _grass_range(min(xs), max(xs))
    j0, j1 = _grass_range(min(ys), max(ys))
    fixed = _fixed(cam)
    if inside_playfield and (i1 - i0) * (j1 - j0) <= MANY_PATCHES:
        np.copyto(canvas, _solid(canvas.shape, scene.bg_color))
        if i1 > i0 and j1 > j0:
            grass = GRASS_GRID[i0:i1, j0:j1].reshape(-1, 2)
            grass = matmul(grass, fixed[:2]) + fixed[2]
            cv2.fillPoly(canvas, _to_int(grass).reshape(-1, 4, 2), scene.grass_color, cv2.LINE_8, SHIFT)
    else:
        _warp_ground(canvas, scene, cam)
    if merge_road:
        _draw_road(canvas, scene, tile_colors, fixed)
        return
    cx, cy = view_center
    _, _, _, near_idx, near_centers, near_ground, n_tiles, near_kerb_keys = scene._near_ground(cx, cy, view_radius)
    dd = near_centers - (cx, cy)
    sel = np.flatnonzero(np.einsum("ij,ij->i", dd, dd) < (view_radius + scene.ground_reach) ** 2)
    if len(sel) == 0:
        return
    k = int(np.searchsorted(sel, n_tiles))  # sel[:k] are tiles, sel[k:] kerbs
    keys = np.concatenate([_color_keys(tile_colors[near_idx[sel[:k]]]), near_kerb_keys[sel[k:] - n_tiles]])
    order = np.argsort(keys, kind="stable")  # by colour, tiles before kerbs, else track order
    pts = _to_int(matmul(near_ground[sel[order]], fixed))
    keys = keys[order].tolist()
    start, prev = 0, keys[0]
    for end in range(1, len(keys) + 1):
        if end < len(keys) and keys[end] == prev:
            continue
        key = prev & (KERB_LAYER - 1)
        cv2.fillPoly(canvas, pts[start:end], (key >> 16, (key >> 8) & 255, key & 255), cv2.LINE_8, SHIFT)
        if end < len(keys):
            start, prev = end, keys[end]


def _draw_road(canvas: np.ndarray, scene: Scene, tile_colors: np.ndarray, fixed: np.ndarray) -> None:
    """The road as one fill of its two edges, then the kerbs: for far views.

    Where a tile is a fraction of an output pixel long, an output pixel averages several
    tiles' shades anyway; filling the outline covers the tiles' very pixels in one polygon
    instead of hundreds (the same mask for 200 seeds checked; where a road overlapped itself,
    even-odd filling would leave the overlap out), and the mean shade stands in for theirs.
    """
    if len(scene.tiles):
        color = tuple(int(round(v)) for v in tile_colors.mean(axis=0).tolist())
        cv2.fillPoly(canvas, _to_int(matmul(scene.road_edges, fixed)), color, cv2.LINE_8, SHIFT)
    n = len(scene.tiles)
    if len(scene.ground) == n:
        return
    pts = _to_int(matmul(scene.ground[n:], fixed))
    for color, i in scene.kerb_groups:
        cv2.fillPoly(canvas, pts[i], color, cv2.LINE_8, SHIFT)


# Car -------------------------------------------------------------------------------------
def _wheel_stripe(phase: float) -> tuple[float, float] | None:
    """The lighter band that shows a wheel turning (gymnasium's ``white_poly``): its two
    local y coordinates (it spans the wheel's width), or ``None`` when hidden."""
    a1, a2 = phase, phase + 1.2
    s1, s2, c1, c2 = math.sin(a1), math.sin(a2), math.cos(a1), math.cos(a2)
    if s1 > 0 and s2 > 0:
        return None
    if s1 > 0:
        c1 = math.copysign(1.0, c1) if c1 != 0 else 0.0
    if s2 > 0:
        c2 = math.copysign(1.0, c2) if c2 != 0 else 0.0
    return WHEEL_R * c1 * SIZE, WHEEL_R * c2 * SIZE


# Local car geometry, homogeneous: 4 wheels × 4 corners, 4 wheels × 4 stripe corners (their
# y filled in per frame), then the hull's 4 polygons; and which body each vertex belongs to.
_HULL_SIZES = [len(p) for p in HULL_POLYS]
_STRIPE_X = [-WHEEL_W * SIZE, WHEEL_W * SIZE, WHEEL_W * SIZE, -WHEEL_W * SIZE]
_CAR_LOCAL = np.concatenate(
    [
        np.array(WHEEL_POLY * 4, dtype=np.float64) * SIZE,
        np.array([(x, 0.0) for x in _STRIPE_X] * 4),
        np.concatenate([np.array(p, dtype=np.float64) for p in HULL_POLYS]) * SIZE,
    ]
)
_CAR_LOCAL = np.concatenate([_CAR_LOCAL, np.ones((len(_CAR_LOCAL), 1))], axis=1)
_CAR_BODY = np.array([k for k in range(4) for _ in range(4)] * 2 + [4] * sum(_HULL_SIZES))
_HULL_STARTS = np.cumsum([32] + _HULL_SIZES).tolist()
_NO_STRIPE = (0.0, 0.0, 0.0, 0.0)


def car_polygons(car: CarView, cam: tuple[float, ...]) -> list[tuple[tuple[int, int, int], list[np.ndarray]]]:
    """The car's polygons in fixed-point image coordinates, grouped by colour in drawing
    order: wheels, their stripes, hull (wheels never overlap, so the grouping is harmless)."""
    a, b, c, d, e, f = cam
    mats = []  # (5, 3, 2) body → image, flat
    for px, py, pa in car.wheel_poses + ((car.x, car.y, car.angle),):
        co, si = math.cos(pa), math.sin(pa)
        mats += (a * co + b * si, d * co + e * si, b * co - a * si, e * co - d * si,
                 a * px + b * py + c, d * px + e * py + f)
    stripes = [_wheel_stripe(p) for p in car.wheel_phases]
    ys = []
    for s in stripes:
        ys += (s[0], s[0], s[1], s[1]) if s else _NO_STRIPE
    local = _CAR_LOCAL.copy()
    local[16:32, 1] = ys
    m = np.array(mats).reshape(5, 3, 2) * ONE  # (5, 3, 2) body → fixed-point image
    pts = _to_int(matmul(local[:, None, :], m[_CAR_BODY])[:, 0, :])
    wheels = list(pts[0:16].reshape(4, 4, 2))
    stripe_polys = [pts[16 + 4 * k: 20 + 4 * k] for k, s in enumerate(stripes) if s is not None]
    hull = [pts[i:j] for i, j in zip(_HULL_STARTS[:-1], _HULL_STARTS[1:])]
    return [(WHEEL_COLOR, wheels), (WHEEL_WHITE, stripe_polys), (HULL_COLOR, hull)]


_last_car_polygons: tuple = (None, None, None)  # (car, cam, car_polygons(car, cam))


def _car_polygons_once(car: CarView, cam: tuple[float, ...]) -> list:
    """``car_polygons``, computed once for a frame's observation and its occlusion mask (the
    same view object and camera); the result is only read, by ``draw_car`` and ``car_coverage``."""
    global _last_car_polygons
    last_car, last_cam, polys = _last_car_polygons
    if car is last_car and cam == last_cam:
        return polys
    polys = car_polygons(car, cam)
    _last_car_polygons = (car, cam, polys)
    return polys


def draw_car(canvas: np.ndarray, car: CarView, cam: tuple[float, ...], particles: bool) -> None:
    if particles:
        fixed = _fixed(cam)
        thickness = max(1, int(round(2 * canvas.shape[1] / WINDOW_W)))
        for p in car.particles:
            pts = matmul(np.asarray(p.poly, dtype=np.float64), fixed[:2]) + fixed[2]
            cv2.polylines(canvas, [_to_int(pts)], False, p.color, thickness, cv2.LINE_8, SHIFT)
    for color, polys in _car_polygons_once(car, cam):
        if polys:
            cv2.fillPoly(canvas, polys, color, cv2.LINE_8, SHIFT)


# Indicators ------------------------------------------------------------------------------
# (colour, bars): bars of one colour are filled in one call, in gymnasium's drawing order
_BAR_GROUPS = [((255, 255, 255), (0,)), ((0, 0, 255), (1, 2)), ((51, 0, 255), (3, 4)),
               ((0, 255, 0), (5,)), ((255, 0, 0), (6,))]


@functools.lru_cache(maxsize=16)
def _bar_background(width: int, height: int) -> np.ndarray:
    W, H = WINDOW_W, WINDOW_H
    win = np.array([(W, H), (W, H - 5 * H / 40.0), (0, H - 5 * H / 40.0), (0, H)], dtype=np.float64)
    out = _to_int(matmul(win, window_to_image(width, height)[:2, :2].T * ONE) + window_to_image(width, height)[:2, 2] * ONE)
    out = out.reshape(1, 4, 2)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _bar_background_rect(width: int, height: int) -> tuple[slice, slice] | None:
    """The pixels ``_bar_background`` fills, as a rectangle of the canvas (``None`` if they
    are not one): assigning it is cheaper than filling the polygon, and the same pixels."""
    mask = np.zeros((height, width), dtype=np.uint8)
    cv2.fillPoly(mask, _bar_background(width, height), 255, cv2.LINE_8, SHIFT)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    rect = (slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
    expected = np.zeros_like(mask)
    expected[rect] = 255
    return rect if np.array_equal(mask, expected) else None


@functools.lru_cache(maxsize=16)
def _bar_scale(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Window → fixed-point canvas coordinates of the indicator bars: (scale, offset)."""
    sx, sy = width / WINDOW_W, height / WINDOW_H
    scale = np.array((sx * ONE, sy * ONE))
    offset = np.array(((0.5 * sx - 0.5) * ONE, (0.5 * sy - 0.5) * ONE))
    scale.setflags(write=False)
    offset.setflags(write=False)
    return scale, offset


# The bars' fixed coordinates [window px]: vertical bars at places 5, 7..10 (x, x + 1 in
# units of s = W / 40) from H - h up; horizontal bars at 20 and 30, from H - 4h to H - 2h.
_BAR_S, _BAR_H = WINDOW_W / 40.0, WINDOW_H / 40.0
_BAR_VERTICAL_X = [(p * _BAR_S, (p + 1) * _BAR_S) for p in (5, 7, 8, 9, 10)]
_BAR_BASE = WINDOW_H - _BAR_H
_BAR_TOP4, _BAR_TOP2 = WINDOW_H - 4 * _BAR_H, WINDOW_H - 2 * _BAR_H
_BAR_HORIZONTAL_P = (20, 30)


def draw_indicators(canvas: np.ndarray, car: CarView, reward: float) -> None:
    """The black bar with speed, ABS, steering and gyro bars, and the score (window coords)."""
    ch, cw = canvas.shape[:2]
    rect = _bar_background_rect(cw, ch)
    if rect is not None:
        canvas[rect] = 0
    else:
        cv2.fillPoly(canvas, _bar_background(cw, ch), (0, 0, 0), cv2.LINE_8, SHIFT)
    H, s, h = WINDOW_H, _BAR_S, _BAR_H
    om = car.wheel_omegas
    values = (car.speed, om[0], om[1], om[2], om[3], car.steer_joint_angle, car.angular_velocity)
    # vertical bars: (place, height in units of h); horizontal bars: (place, length in units of s)
    vertical = (0.02 * car.speed, 0.01 * om[0], 0.01 * om[1], 0.01 * om[2], 0.01 * om[3])
    horizontal = (-10.0 * car.steer_joint_angle, -0.8 * car.angular_velocity)
    flat = []
    for (x0, x1), v in zip(_BAR_VERTICAL_X, vertical):
        top = H - (h + h * v)
        flat += (x0, top, x1, top, x1, _BAR_BASE, x0, _BAR_BASE)
    for p, v in zip(_BAR_HORIZONTAL_P, horizontal):
        x0, x1 = p * s, (p + v) * s
        flat += (x0, _BAR_TOP4, x1, _BAR_TOP4, x1, _BAR_TOP2, x0, _BAR_TOP2)
    scale, offset = _bar_scale(cw, ch)
    pts = _to_int(np.array(flat).reshape(7, 4, 2) * scale + offset)
    for color, bars in _BAR_GROUPS:
        shown = [pts[i] for i in bars if abs(values[i]) > 1e-4]
        if shown:
            cv2.fillPoly(canvas, shown, color, cv2.LINE_8, SHIFT)
    patch, region = _score_stamp(f"{reward:04.0f}", cw, ch)
    if patch is not None:
        dst = canvas[region]
        np.maximum(dst, patch, out=dst)


@functools.lru_cache(maxsize=256)
def _score_stamp(text: str, width: int, height: int) -> tuple[np.ndarray | None, tuple[slice, slice]]:
    """The score's pixels and where they go on a ``width×height`` canvas: pygame's 42 px
    freesansbold, its ink about 31 px tall and centred at (60, H - 55) in the window."""
    sx, sy = width / WINDOW_W, height / WINDOW_H
    patch = _score_patch(text, sx, sy)
    cx = sx * 60.0 + 0.5 * sx - 0.5
    cy = sy * (WINDOW_H - WINDOW_H * 2.5 / 40.0 - 5.0) + 0.5 * sy - 0.5
    x0 = int(round(cx - patch.shape[1] / 2))
    y0 = int(round(cy - patch.shape[0] / 2))
    x1, y1 = x0 + patch.shape[1], y0 + patch.shape[0]
    cx0, cy0 = max(x0, 0), max(y0, 0)
    cx1, cy1 = min(x1, width), min(y1, height)
    if cx1 <= cx0 or cy1 <= cy0:
        return None, (slice(0, 0), slice(0, 0))
    return patch[cy0 - y0: cy1 - y0, cx0 - x0: cx1 - x0], (slice(cy0, cy1), slice(cx0, cx1))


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


# Frames ----------------------------------------------------------------------------------
def render(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float,
           size: tuple[int, int], supersample: int, particles: bool) -> np.ndarray:
    """One frame of ``size = (width, height)``: the car-centred, rotated view with indicators."""
    width, height = size
    zoom = zoom_at(t)
    far = zoom * TRACK_DETAIL_STEP * height / WINDOW_H < FAR_TILE_PX
    cw, ch = width * supersample, height * supersample
    cam = camera(car.x, car.y, car.angle, zoom, cw, ch)
    canvas = np.empty((ch, cw, 3), dtype=np.uint8)
    # The window's centre in world coordinates, and the radius of a circle around the window.
    center = _unproject(cam, cw / 2, ch / 2)
    radius = math.hypot(WINDOW_W / 2, WINDOW_H / 2) / zoom
    draw_ground(canvas, scene, tile_colors, cam, center, radius, merge_road=far)
    draw_car(canvas, car, cam, particles)
    draw_indicators(canvas, car, reward)
    return shrink(canvas, width, height)


def render_state_pixels(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float) -> np.ndarray:
    return render(scene, tile_colors, car, t, reward, (STATE_W, STATE_H), SUPERSAMPLE, particles=False)


def render_video_frame(scene: Scene, tile_colors: np.ndarray, car: CarView, t: float, reward: float) -> np.ndarray:
    return render(scene, tile_colors, car, t, reward, (VIDEO_W, VIDEO_H), 2, particles=True)


def car_coverage(car: CarView, t: float) -> np.ndarray:
    """(96, 96) float coverage of the car in the observation: it hides objects beneath it."""
    cw, ch = STATE_W * SUPERSAMPLE, STATE_H * SUPERSAMPLE
    mask = np.zeros((ch, cw), dtype=np.uint8)
    polys = [p for _, group in _car_polygons_once(car, camera(car.x, car.y, car.angle, zoom_at(t), cw, ch)) for p in group]
    for p in polys:  # one at a time: where polygons overlap, one fillPoly call would leave holes
        cv2.fillPoly(mask, [p], 255, cv2.LINE_8, SHIFT)
    cover = shrink(mask, STATE_W, STATE_H).astype(np.float32) / 255.0
    bar_row = BAR_TOP * STATE_H / WINDOW_H
    cover[int(math.floor(bar_row)):] = 1.0
    return cover
