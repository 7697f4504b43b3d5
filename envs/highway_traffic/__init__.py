"""The ``highway-traffic`` family: the highway roads with highway-env's IDM traffic around the car.

- ``fleet`` — highway-env's ``IDMVehicle`` model (IDM, lane-keeping control, kinematic
  bicycle), vectorised over every vehicle, and box collisions;
- ``env`` — ``HighwayTraffic`` (``roadside/HighwayTraffic-v0``): ``HighwayRoad`` with a fleet
  laid out per episode, a target vehicle, time to collision.
"""

from roadside.envs.highway_traffic.env import HighwayTraffic
from roadside.envs.highway_traffic.fleet import Fleet, LaneTable

__all__ = ["Fleet", "HighwayTraffic", "LaneTable"]
