"""Which road tiles a car part touches: Box2D's sensor contacts, found by Chipmunk in C.

Box2D reports a sensor contact while two polygons come within their skins (0.01 world units
each) of one another, and tests at the start of its step, with the positions the step starts
from. Chipmunk collides at the start of ``space.step``, where the car's bodies do not move
(see physics.py), and a polygon of radius r reaches r beyond its edges: tiles of radius 0.02
touch the car's radius-0 parts exactly when Box2D's would (the car's mass stays Box2D's).
Begin/separate handlers keep each wheel's tile set and report first touches to the env.

Some 300 tile shapes would cost more than the rest of ``reset()``, so a tile becomes a
shape only when the car comes near it; the car moves at most 2 units a step, so a refresh
every ``MARGIN`` units of travel is enough.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pymunk

from roadside.envs.carracing.constants import POLYGON_RADIUS
from roadside.envs.carracing.track import quad_extents

SKIN = 2 * POLYGON_RADIUS
CAR_RADIUS = 3.5  # [world units] bounds every car part's distance from the hull origin
MARGIN = 6.0  # [world units] of hull travel between refreshes of the nearby tiles
ROAD = pymunk.ShapeFilter(categories=0b10, mask=0b01)  # tiles touch car parts (category 0b01) only
WHEEL_TYPES = (1, 2, 3, 4)
HULL_TYPE = 5
TILE_TYPE = 6


class TileSensors:
    """The road tiles near the car, as static sensor shapes in the car's space.

    ``on_touch(tile, wheel)`` runs when a car part begins touching a tile: ``wheel`` is the
    wheel's index, or ``None`` for a hull part.
    """

    def __init__(self, car, tiles: np.ndarray, on_touch: Callable[[int, int | None], None]):
        self.car = car
        self.tiles = tiles
        self.on_touch = on_touch
        self._centers, r2 = quad_extents(tiles)
        reach = np.sqrt(r2) + CAR_RADIUS + SKIN + MARGIN
        self._reach2 = reach * reach
        self._added = np.zeros(len(tiles), dtype=bool)
        self._tile_of: dict[pymunk.Shape, int] = {}
        self._anchor = (np.inf, np.inf)
        space = car.space
        for k, w in enumerate(car.wheels):
            w.shape.collision_type = WHEEL_TYPES[k]
            space.on_collision(WHEEL_TYPES[k], TILE_TYPE, begin=self._wheel_begin, separate=self._wheel_end, data=k)
        for shape in car.hull_shapes:
            shape.collision_type = HULL_TYPE
        space.on_collision(HULL_TYPE, TILE_TYPE, begin=self._hull_begin)

    def update(self) -> None:
        """Make shapes of the tiles the car could touch before it next travels ``MARGIN``."""
        hx, hy = self.car.hull.position
        ax, ay = self._anchor
        if (hx - ax) ** 2 + (hy - ay) ** 2 < MARGIN * MARGIN:
            return
        self._anchor = (hx, hy)
        d = self._centers - (hx, hy)
        new = np.flatnonzero((np.einsum("ij,ij->i", d, d) < self._reach2) & ~self._added)
        if len(new) == 0:
            return
        self._added[new] = True
        body = self.car.space.static_body
        shapes = []
        for i in new.tolist():
            shape = pymunk.Poly(body, self.tiles[i].tolist(), radius=SKIN)
            shape.sensor = True
            shape.collision_type = TILE_TYPE
            shape.filter = ROAD
            self._tile_of[shape] = i
            shapes.append(shape)
        self.car.space.add(*shapes)

    def _wheel_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, k: int) -> None:
        i = self._tile_of[arbiter.shapes[1]]
        self.car.wheels[k].tiles.add(i)
        self.on_touch(i, k)

    def _wheel_end(self, arbiter: pymunk.Arbiter, space: pymunk.Space, k: int) -> None:
        # Chipmunk also separates everything when a space is freed; its shapes may be gone.
        self.car.wheels[k].tiles.discard(self._tile_of.get(arbiter.shapes[1]))

    def _hull_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        self.on_touch(self._tile_of[arbiter.shapes[1]], None)
