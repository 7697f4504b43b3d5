"""The HighwayRoad renderer: (pose, speed, traffic) → ``uint8`` frame, a pure function of state.

World polygons sampled from the highway-env lanes (``RoadPolygons``) are mapped by the camera
matrix and filled with ``cv2.fillPoly`` at 2×, then box-filtered down (``cv2.INTER_AREA``) to
the size asked for (no pygame, no window). The camera puts the car between the two middle
pixel columns and the indicator bar is symmetric, so a mirrored world gives the flipped frame
up to OpenCV's scan conversion, which is not exactly mirror-symmetric: about 1 % of the pixels,
along slanted edges, differ by up to half a colour step (≈ 0.4/255 mean absolute difference
over a drive).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import cv2
import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from roadside.envs.highway.constants import (
    EGO_COLOR,
    GRASS_COLOR,
    MARKING_COLOR,
    ROAD_COLOR,
    SPEED_BAR_FULL,
    TRAFFIC_COLOR,
)
from roadside.envs.highway.coordinates import RoadPolygons

WINDOW_FALLBACK = 10.0  # [m] farther off the road than this, every dash is drawn
SUPERSAMPLE = 2  # polygons are filled at 2× and box-filtered down (cv2.INTER_AREA)
_SHIFT = 4  # fractional bits of the polygon vertices given to cv2.fillPoly


@dataclass(frozen=True)
class ViewSpec:
    """A camera: image size, metres → pixel scale and where the car sits in the image."""

    width: int  # [px]
    height: int  # [px]
    scale: float  # [px/m]
    bar_height: int  # [px] indicator bar at the bottom

    @property
    def car_pixel(self) -> tuple[float, float]:
        """The car's centre: horizontally centred (between two pixel columns for even widths,
        so that a mirrored world gives the flipped frame), at 1/4 of the height from the
        bottom."""
        return (self.width - 1) / 2, self.height * 3 / 4


# The observation: 1.75 px/m (the scaling of highway-env's GrayscaleObservation at 96×96)
# makes the 12 m, 3-lane road 21 px wide, as CarRacing's road (≈ 20.7 px) in its 96×96 view;
# the 2 m × 5 m car is 3.5 × 8.75 px (drawn 4 × 9). The view reaches 41 m ahead, 14 m behind.
OBS_VIEW = ViewSpec(width=96, height=96, scale=1.75, bar_height=12)
# The video frame (render_mode="rgb_array"): 600 × 400 at 7 px/m, the same 1/8 bar.
RENDER_VIEW = ViewSpec(width=600, height=400, scale=7.0, bar_height=50)


def camera_matrix(view: ViewSpec, x: float, y: float, heading: float) -> np.ndarray:
    """3×3 homogeneous world → pixel map (pixel centres at integers): car at ``view.car_pixel``,
    its heading pointing up the image and its right pointing right."""
    c, s = math.cos(heading), math.sin(heading)
    fx, fy = c, s  # forward
    rx, ry = s, -c  # right
    k = view.scale
    cu, cv = view.car_pixel
    return np.array([
        [k * rx, k * ry, cu - k * (x * rx + y * ry)],
        [-k * fx, -k * fy, cv + k * (x * fx + y * fy)],
        [0.0, 0.0, 1.0],
    ])


class ViewRenderer:
    """Draws frames of one view. Everything constant in the image (the ego car, the bar) is
    prepared once; per frame only the world polygons are transformed and filled."""

    def __init__(self, view: ViewSpec, polygons: RoadPolygons) -> None:
        self.view = view
        self.polygons = polygons
        self.ss_size = (view.width * SUPERSAMPLE, view.height * SUPERSAMPLE)
        cu, cv = view.car_pixel
        # Output pixel u covers supersampled pixels S·u … S·u + S − 1, centred at S·u + (S−1)/2.
        self.ss_car = (SUPERSAMPLE * cu + (SUPERSAMPLE - 1) / 2,
                       SUPERSAMPLE * cv + (SUPERSAMPLE - 1) / 2)
        self.ss_scale = view.scale * SUPERSAMPLE
        self.grass = np.empty((self.ss_size[1], self.ss_size[0], 3), dtype=np.uint8)
        self.grass[:] = GRASS_COLOR.astype(np.uint8)
        # Dashes are drawn only near the car: a visible point is at most ``reach`` m away, and
        # on this road its road coordinate differs by at most ~1.3× that (arc vs chord, inner
        # edge vs centre line); beyond WINDOW_FALLBACK m off the road all are drawn.
        self.reach = math.hypot(max(cu, view.width - cu), max(cv, view.height - cv)) / view.scale
        self.window = 1.5 * self.reach + 5.0
        self._road = tuple(int(v) for v in ROAD_COLOR)
        self._mark = tuple(int(v) for v in MARKING_COLOR)
        self._traffic = tuple(int(v) for v in TRAFFIC_COLOR)
        # Closed rings: the surface, then the two edge lines; the dashes after them.
        sd = polygons.sides
        rings = [np.concatenate([sd[0], sd[1][::-1]]), np.concatenate([sd[2], sd[3][::-1]]),
                 np.concatenate([sd[4], sd[5][::-1]])]
        self._ring_points = np.ascontiguousarray(np.concatenate(rings))
        self._ring_ends = tuple(np.cumsum([len(r) for r in rings]).tolist())
        self._dash_points = np.ascontiguousarray(polygons.dashes.reshape(-1, 2))
        self._dash_s_list = polygons.dash_s.tolist()
        # The ego car and the indicator bar are drawn into the supersampled image too, so the
        # one box filter anti-aliases everything alike. The car: a 2 m × 5 m box at the car
        # pixel; the bar: black, bottom ``bar_height`` rows; in it a white speed bar grows
        # from the centre to both sides (symmetric, so a mirrored world gives the flipped
        # frame; a steering bar would not), full at SPEED_BAR_FULL.
        f = 1 << _SHIFT
        half_w = Vehicle.WIDTH / 2 * self.ss_scale
        half_l = Vehicle.LENGTH / 2 * self.ss_scale
        ucar, vcar = self.ss_car
        car = np.array([[ucar - half_w, vcar - half_l], [ucar + half_w, vcar - half_l],
                        [ucar + half_w, vcar + half_l], [ucar - half_w, vcar + half_l]])
        self._car = np.rint(car * f).astype(np.int32)
        self._ego = tuple(int(v) for v in EGO_COLOR)
        self.bar_top = view.height - view.bar_height
        self._ss_bar_top = self.bar_top * SUPERSAMPLE
        # cv2.fillPoly fills every pixel whose centre lies in the polygon, boundary included,
        # so the speed bar's rows are given by their first and last pixel centres.
        self._speed_v = ((self.bar_top + round(view.bar_height / 4)) * SUPERSAMPLE,
                         (self.bar_top + round(view.bar_height * 3 / 4)) * SUPERSAMPLE - 1)
        self.speed_half_max = view.width * 0.4 * SUPERSAMPLE  # [ss px]
        mask = np.zeros((self.ss_size[1], self.ss_size[0]), dtype=np.uint8)
        cv2.fillPoly(mask, [self._car], 255, cv2.LINE_8, _SHIFT)
        occlusion = cv2.resize(mask, (view.width, view.height),
                               interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        occlusion[self.bar_top:] = 1.0
        self.static_occlusion = occlusion

    def _to_ss_pixels(
        self, points: np.ndarray, x: float, y: float, c: float, s: float
    ) -> np.ndarray:
        """World points ``(N, 2)`` → supersampled pixels as cv2.fillPoly fixed point ``(N, 2)``
        int32: ``camera_matrix`` composed with the supersampling and the fixed-point scale."""
        k = self.ss_scale * (1 << _SHIFT)
        cu, cv = (v * (1 << _SHIFT) for v in self.ss_car)
        # u = cu + k·right, v = cv − k·ahead; right = (p − car)·(s, −c), ahead = (p − car)·(c, s)
        m = np.array([[k * s, -k * c, cu - k * (x * s - y * c)],
                      [-k * c, -k * s, cv + k * (x * c + y * s)]])
        out = cv2.transform(points.reshape(-1, 1, 2), m).reshape(-1, 2)
        return np.rint(out).astype(np.int32)

    def _speed_quad(self, speed: float) -> np.ndarray | None:
        half = self.speed_half_max * min(max(speed, 0.0) / SPEED_BAR_FULL, 1.0)
        if half <= 0.0:
            return None
        f = 1 << _SHIFT
        u0, u1 = round((self.ss_car[0] - half) * f), round((self.ss_car[0] + half) * f)
        v0, v1 = round(self._speed_v[0] * f), round(self._speed_v[1] * f)
        return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], dtype=np.int32)

    def draw(
        self,
        x: float,
        y: float,
        heading: float,
        speed: float,
        road_s: float,
        road_d: float = 0.0,
        traffic: list[tuple[float, float, float, float, float]] = (),
    ) -> tuple[np.ndarray, np.ndarray]:
        """One frame: grass, road, markings, traffic, ego car, indicator bar.

        ``road_s``, ``road_d``: the car's road coordinate and distance to the road [m] (to cut
        out the visible part of the road); ``traffic`` holds ``(x, y, heading, length, width)``
        boxes. Returns the ``uint8 (H, W, 3)`` frame and the ``float32 (H, W)`` coverage of
        what lies above the ground (traffic, car, bar)."""
        view = self.view
        c, s = math.cos(heading), math.sin(heading)
        if road_d > WINDOW_FALLBACK:
            d0, d1 = 0, len(self._dash_s_list)
        else:
            d0 = bisect.bisect_left(self._dash_s_list, road_s - self.window)
            d1 = bisect.bisect_right(self._dash_s_list, road_s + self.window)
        world = self._ring_points
        if d1 > d0:
            world = np.concatenate([world, self._dash_points[4 * d0:4 * d1]])
        pts = self._to_ss_pixels(world, x, y, c, s)
        r0, r1, r2 = self._ring_ends
        img = self.grass.copy()
        cv2.fillPoly(img, [pts[:r0]], self._road, cv2.LINE_8, _SHIFT)
        marks = [pts[r0:r1], pts[r1:r2]]
        marks.extend(pts[r2:].reshape(-1, 4, 2))
        cv2.fillPoly(img, marks, self._mark, cv2.LINE_8, _SHIFT)
        occlusion = self.static_occlusion
        boxes = None
        if len(traffic):
            t = np.asarray(traffic, dtype=np.float64).reshape(-1, 5)
            t = t[np.hypot(t[:, 0] - x, t[:, 1] - y) <= self.reach + t[:, 3]]
            if len(t):
                ch, sh = np.cos(t[:, 2]), np.sin(t[:, 2])
                f = np.stack([ch, sh], axis=-1) * (t[:, 3:4] / 2)
                r = np.stack([sh, -ch], axis=-1) * (t[:, 4:5] / 2)
                p = t[:, :2]
                boxes = np.stack([p + f + r, p + f - r, p - f - r, p - f + r], axis=1)  # (K, 4, 2)
        if boxes is not None:
            quads = list(self._to_ss_pixels(boxes.reshape(-1, 2), x, y, c, s).reshape(-1, 4, 2))
            cv2.fillPoly(img, quads, self._traffic, cv2.LINE_8, _SHIFT)
            mask = np.zeros(img.shape[:2], dtype=np.uint8)
            cv2.fillPoly(mask, quads, 255, cv2.LINE_8, _SHIFT)
            cover = cv2.resize(mask, (view.width, view.height), interpolation=cv2.INTER_AREA)
            occlusion = np.maximum(occlusion, cover.astype(np.float32) / 255.0)
        cv2.fillPoly(img, [self._car], self._ego, cv2.LINE_8, _SHIFT)
        img[self._ss_bar_top:] = 0
        quad = self._speed_quad(speed)
        if quad is not None:
            cv2.fillPoly(img, [quad], self._mark, cv2.LINE_8, _SHIFT)
        frame = cv2.resize(img, (view.width, view.height), interpolation=cv2.INTER_AREA)
        return frame, occlusion

