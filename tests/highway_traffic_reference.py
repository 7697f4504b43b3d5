"""highway-env's own env on a HighwayTraffic road, with the same traffic as stock ``IDMVehicle``s.

The reference for ``roadside/HighwayTraffic-v0``: the same road network (``build_network``),
an ego ``Vehicle`` where ours starts, and one highway-env ``IDMVehicle`` (lane changes off) for
every vehicle of our fleet's layout, at its position, heading and speeds. Its observation is
highway-env's ``GrayscaleObservation`` at 96×96 and 1.75 px/m (rendered offscreen by pygame).
Used side by side with ours by ``tests/test_highway_traffic.py`` (trajectories, pixels) and
``bench/tests/test_bench_highway_traffic.py`` (speed).
"""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # highway-env's pygame, no window
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle

from roadside.envs.highway.constants import FPS
from roadside.envs.highway.geometry import RoadShape, build_network
from roadside.envs.highway_traffic.env import ROAD_PATH, HighwayTraffic


def layout_of(env: HighwayTraffic) -> dict:
    """What the reference needs to start where ``env`` (just reset) is: road, shape, ego pose
    and speed, and every fleet vehicle's state, lane, edge and target speed."""
    f, ego = env.fleet, env.vehicle
    return {"road": env.road_name, "shape": env.shape,
            "ego": (float(ego.position[0]), float(ego.position[1]), float(ego.heading), float(ego.speed)),
            "fleet": [(float(f.x[k]), float(f.y[k]), float(f.heading[k]), float(f.speed[k]),
                       float(f.target_speed[k]), int(f.lane[k]), int(f.edge[k])) for k in range(len(f))]}


class TrafficReference(AbstractEnv):
    """highway-env's env on our road with our layout's traffic (``config["layout"]``)."""

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update({
            "observation": {"type": "GrayscaleObservation", "observation_shape": (96, 96), "stack_size": 1,
                            "weights": [0.2989, 0.5870, 0.1140], "scaling": 1.75},
            "action": {"type": "ContinuousAction"},
            "simulation_frequency": FPS, "policy_frequency": FPS,  # one simulation step per env step
            "duration": 1e9,
            "layout": None,
        })
        return config

    def define_spaces(self) -> None:
        super().define_spaces()
        # highway-env's viewer draws nothing with SDL_VIDEODRIVER=dummy unless turned back on
        self.observation_type.viewer.enabled = True

    def _reset(self) -> None:
        layout = self.config["layout"]
        shape: RoadShape = layout["shape"]
        self.road = Road(network=build_network(layout["road"], shape), np_random=self.np_random)
        x, y, heading, speed = layout["ego"]
        ego = self.action_type.vehicle_class(self.road, np.array([x, y]), heading, speed)
        self.road.vehicles.append(ego)
        self.controlled_vehicles = [ego]
        for x, y, heading, speed, target_speed, lane, edge in layout["fleet"]:
            v = IDMVehicle(self.road, np.array([x, y]), heading, speed,
                           target_lane_index=(ROAD_PATH[edge], ROAD_PATH[edge + 1], lane),
                           target_speed=target_speed, enable_lane_change=False)
            self.road.vehicles.append(v)

    def _reward(self, action) -> float:
        return 0.0

    def _is_terminated(self) -> bool:
        return False

    def _is_truncated(self) -> bool:
        return False

    def fleet_state(self) -> np.ndarray:
        """``(N, 4)`` x, y, heading, speed of the IDM vehicles, in layout order."""
        return np.array([[v.position[0], v.position[1], v.heading, v.speed] for v in self.road.vehicles[1:]])


def reference_for(env: HighwayTraffic) -> TrafficReference:
    ref = TrafficReference(config={"layout": layout_of(env)})
    ref.reset(seed=0)
    return ref
