"""The agent state δ shared by every env family: what the attacker's dynamics g acts on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AgentState:
    """Pose and motion of the ego car in world units.

    ``angle`` follows Box2D/CarRacing: radians, counter-clockwise, and the car faces its
    local +y axis, so the heading vector is ``(-sin(angle), cos(angle))``.
    """

    x: float  # [world units]
    y: float  # [world units]
    angle: float  # [rad]
    vx: float  # [world units / s]
    vy: float  # [world units / s]
    angular_velocity: float  # [rad / s]

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y], dtype=np.float64)

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.vx, self.vy], dtype=np.float64)

    @property
    def speed(self) -> float:
        return float(np.hypot(self.vx, self.vy))

    def as_array(self) -> np.ndarray:
        """``[x, y, angle, vx, vy, angular_velocity]`` as float64."""
        return np.array(
            [self.x, self.y, self.angle, self.vx, self.vy, self.angular_velocity], dtype=np.float64
        )
