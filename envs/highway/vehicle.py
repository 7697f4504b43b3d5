"""The vehicles on the road: the ego car and the IDM traffic, both highway-env's.

The ego car is highway-env's kinematic bicycle ``Vehicle`` with only its lane book-keeping
replaced (by the road coordinates of the one road path), driven by CarRacing's
``(steer, gas, brake)`` and read back as a CarRacing agent state; traffic is highway-env's
``IDMVehicle``, placed ahead of the start from the env's random generator.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from roadside.envs.agent_state import AgentState
from roadside.envs.highway.constants import (
    DT,
    LANE_COUNT,
    MAX_ACCELERATION,
    MAX_BRAKING,
    MAX_STEERING,
    ROAD_NODES,
    START_S,
)
from roadside.envs.highway.coordinates import RoadSection, road_coordinates


def validate_action(action: np.ndarray) -> tuple[float, float, float]:
    """A CarRacing action ``(steer, gas, brake)``, checked (three finite numbers, else
    ``ValueError``) and clipped to the action box: what ``EgoVehicle.drive`` takes."""
    accepted = "(steer, gas, brake) with steer in [-1, 1], gas in [0, 1], brake in [0, 1]"
    arr = np.asarray(action)
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"action {action!r} (dtype {arr.dtype}) is not accepted; "
                         f"expected 3 numbers {accepted}")
    if arr.shape != (3,):
        raise ValueError(f"action of shape {arr.shape} ({action!r}) is not accepted; "
                         f"expected shape (3,) {accepted}")
    steer, gas, brake = map(float, arr.tolist())
    if not (math.isfinite(steer) and math.isfinite(gas) and math.isfinite(brake)):
        raise ValueError(f"action {[steer, gas, brake]} contains NaN or inf; "
                         f"expected {accepted}")
    return (min(max(steer, -1.0), 1.0), min(max(gas, 0.0), 1.0), min(max(brake, 0.0), 1.0))


class EgoVehicle(Vehicle):
    """highway-env's kinematic ``Vehicle`` (its ``step`` is untouched); only the lane
    book-keeping after each step is replaced: instead of searching every lane of the network
    (``get_closest_lane_index``, most of a step's cost), the lane comes from the road
    coordinates of the one road path, which the env needs anyway for rewards and drawing.

    ``sections`` and ``offsets`` are the env's ``road_sections`` and ``lane_offsets`` of the
    road's network."""

    def __init__(
        self,
        road: Road,
        position,
        heading: float,
        speed: float,
        sections: list[RoadSection],
        offsets: list[list[float]],
    ) -> None:
        self._sections = sections
        self._offsets = offsets
        self.road_s, self.road_lat, self.road_d = 0.0, 0.0, 0.0
        super().__init__(road, position, heading, speed)
        self.on_state_update()

    def on_state_update(self) -> None:
        s, lat, d, i = road_coordinates(self._sections, self.position[0], self.position[1])
        self.road_s, self.road_lat, self.road_d = s, lat, d
        offsets = self._offsets[i]
        lane_id = min(range(len(offsets)), key=lambda k: abs(lat - offsets[k]))
        self.lane_index = (ROAD_NODES[i], ROAD_NODES[i + 1], lane_id)
        self.lane = self.road.network.get_lane(self.lane_index)

    def drive(self, steer: float, gas: float, brake: float) -> None:
        """Set the control of the next step from a clipped CarRacing action: the wheel angle is
        ``−steer · MAX_STEERING`` (highway-env's steering is positive to the left), the
        acceleration ``gas · MAX_ACCELERATION − brake · MAX_BRAKING``, but braking only brings
        the car to rest within the step and never reverses it."""
        acceleration = gas * MAX_ACCELERATION - brake * MAX_BRAKING
        if acceleration < 0.0 and self.speed + acceleration * DT < 0.0:
            acceleration = -max(self.speed, 0.0) / DT  # brake to rest, never into reverse
        self.act({"steering": -steer * MAX_STEERING, "acceleration": acceleration})

    def corners(self) -> np.ndarray:
        """``(4, 2)`` world corners of the car's box: front right, front left, rear left, rear
        right."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        f = np.array([c, s]) * self.LENGTH / 2
        r = np.array([s, -c]) * self.WIDTH / 2
        p = self.position
        return np.array([p + f + r, p + f - r, p - f - r, p - f + r])

    def agent_state(self) -> AgentState:
        """The state in the CarRacing convention (``angle = heading − π/2``). The velocity is
        that of the car's centre in the bicycle model, ``speed · (cos, sin)(heading + β)``, β
        the slip angle of the current steering."""
        beta = math.atan(0.5 * math.tan(float(self.action["steering"])))
        vx = self.speed * math.cos(self.heading + beta)
        vy = self.speed * math.sin(self.heading + beta)
        omega = self.speed * math.sin(beta) / (self.LENGTH / 2)
        return AgentState(float(self.position[0]), float(self.position[1]),
                          float(self.heading) - math.pi / 2, float(vx), float(vy), float(omega))


def add_traffic(road: Road, network: RoadNetwork, rng: np.random.Generator, count: int,
                lanes: int = LANE_COUNT) -> None:
    """Append ``count`` IDM vehicles ahead of the start to ``road.vehicles``, on random lanes at
    random speeds, drawn from ``rng`` (the env's ``self.np_random``) in a fixed order."""
    for i in range(count):
        lane_id = int(rng.integers(lanes))
        lane = network.get_lane(("a", "b", lane_id))
        lon = START_S + 25.0 + 18.0 * i + float(rng.uniform(-4.0, 4.0))
        speed = float(rng.uniform(6.0, 12.0))
        v = IDMVehicle(road, lane.position(lon, 0.0), lane.heading_at(lon), speed,
                       target_lane_index=("a", "b", lane_id), target_speed=speed)
        v.plan_route_to(ROAD_NODES[-1])
        road.vehicles.append(v)
