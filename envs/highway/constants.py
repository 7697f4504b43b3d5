"""Constants of the HighwayRoad env, with their units, shared by geometry, road coordinates,
renderer and env."""

import math

import numpy as np
from highway_env.road.lane import AbstractLane
from highway_env.vehicle.kinematics import Vehicle

FPS = 50  # [Hz] simulation and control rate, as CarRacing
DT = 1.0 / FPS  # [s]

LANE_WIDTH = AbstractLane.DEFAULT_WIDTH  # [m] 4 m, highway-env's default
LANE_COUNT = 3
ROAD_HALF_WIDTH = LANE_COUNT * LANE_WIDTH / 2  # [m]
STRAIGHT_IN = 60.0  # [m] straight stretch before the bend
ARC_RADIUS = 50.0  # [m] radius of the centre lane in the bend
ARC_ANGLE = math.pi / 2  # [rad] the bend turns by a quarter circle
STRAIGHT_OUT = 100.0  # [m] straight stretch after the bend
ROAD_LENGTH = STRAIGHT_IN + ARC_RADIUS * ARC_ANGLE + STRAIGHT_OUT  # [m] ≈ 238.5, every variant
ROAD_NODES = ("a", "b", "c", "d")  # the road is the path a → b → c → d of the network
CENTRE_LANE = 1  # lane id of the centre lane (lateral offset 0) on every edge
ROAD_NAMES = ("straight", "left", "right")

MAX_STEERING = math.pi / 4  # [rad] highway-env ContinuousAction.STEERING_RANGE
MAX_ACCELERATION = 5.0  # [m/s²] full gas, highway-env ContinuousAction.ACCELERATION_RANGE
MAX_BRAKING = 5.0  # [m/s²] full brake; braking stops the car, it never reverses it
SPEED_BAR_FULL = Vehicle.MAX_SPEED  # [m/s] speed at which the speed bar is full

START_S = 5.0  # [m] default start: centre lane, 5 m after the road start, at rest
PROGRESS_REWARD = 1000.0 / ROAD_LENGTH  # [1/m] a full road pays 1000, as a CarRacing lap
FRAME_PENALTY = 0.1  # per step, as CarRacing
OFF_ROAD_PENALTY = 100.0  # once, when the car is fully off the road (episode ends)
CRASH_PENALTY = 100.0  # once, when the car hits another vehicle (episode ends)

GRASS_COLOR = np.array([102, 204, 102], dtype=np.float32)  # CarRacing's grass
ROAD_COLOR = np.array([102, 102, 102], dtype=np.float32)  # CarRacing's road
MARKING_COLOR = np.array([255, 255, 255], dtype=np.float32)
EGO_COLOR = np.array([204, 0, 0], dtype=np.float32)  # CarRacing's hull (0.8, 0, 0)
TRAFFIC_COLOR = np.array([50, 50, 200], dtype=np.float32)
# The indicator bar is black with a white speed bar.

MARKING_WIDTH = 0.4  # [m]
EDGE_LINE_INSET = 0.4  # [m] the continuous edge lines' centres lie this far inside the road's edges
EDGE_LINE_OFFSET = ROAD_HALF_WIDTH - EDGE_LINE_INSET  # [m] |lateral| of the edge lines (default road)
DASH_LENGTH = 3.0  # [m] lane divider dash
DASH_PERIOD = 9.0  # [m] dash + gap
