"""HighwayRoad: a CarRacing-style pixel env on highway-env roads and highway-env vehicle dynamics.

One idea per module:

- ``constants`` — sizes, rates, limits, rewards and colours, with their units.
- ``geometry`` — the road variants as highway-env ``RoadNetwork`` graphs of ``StraightLane``
  and ``CircularLane`` lanes, of a ``RoadShape`` (lanes, bend radius and angle, straight
  lengths; the default is the hand-placed scenarios' road). ``"left"`` is built once; ``"right"`` is ``mirror_network`` of it
  (y → −y, phases negated, arc direction flipped), so the two are mirror images by
  construction; ``mirror_pose`` mirrors a start pose alike.
- ``coordinates`` — road coordinates ``(s, lateral, signed distance)`` of a world point against
  the road's centre lanes, used by the reward, the lane book-keeping and ``on_road`` alike; and
  the road surface, edge lines and dashes as world polygons sampled from the lanes.
- ``render`` — (pose, speed, traffic) → ``uint8`` frame with OpenCV (no pygame, no window).
- ``vehicle`` — the ego car (highway-env's bicycle ``Vehicle``, driven by CarRacing's
  ``(steer, gas, brake)``) and the IDM traffic.
- ``env`` — the gymnasium env ``HighwayRoad`` (``roadside/HighwayRoad-v0``): actions, physics
  stepping, rewards, physical objects.

World frame
-----------
World coordinates are highway-env's metres, read as a right-handed frame with **y up** (the
frame CarRacing and this package draw in). highway-env's ``heading`` is the angle of the
velocity from +x, counter-clockwise; a *positive* highway-env steering angle makes the heading
grow, i.e. turns the car **left** (counter-clockwise) in this frame. (highway-env's own pygame
viewer draws y downwards, where the same motion looks like a right turn.) The CarRacing
convention used by ``start_pose`` and ``agent_state()`` is ``angle = heading − π/2``: the car
faces its local +y, heading vector ``(−sin angle, cos angle)``. Mirroring y → −y maps a
highway heading ``h`` to ``−h`` and a CarRacing angle ``a`` to ``−a − π`` (see ``mirror_pose``).
"""

from roadside.envs.highway.constants import (
    ARC_ANGLE,
    ARC_RADIUS,
    CENTRE_LANE,
    CRASH_PENALTY,
    DASH_LENGTH,
    DASH_PERIOD,
    DT,
    EDGE_LINE_OFFSET,
    EGO_COLOR,
    FPS,
    FRAME_PENALTY,
    GRASS_COLOR,
    LANE_COUNT,
    LANE_WIDTH,
    MARKING_COLOR,
    MARKING_WIDTH,
    MAX_ACCELERATION,
    MAX_BRAKING,
    MAX_STEERING,
    OFF_ROAD_PENALTY,
    PROGRESS_REWARD,
    ROAD_COLOR,
    ROAD_HALF_WIDTH,
    ROAD_LENGTH,
    ROAD_NAMES,
    ROAD_NODES,
    SPEED_BAR_FULL,
    START_S,
    STRAIGHT_IN,
    STRAIGHT_OUT,
    TRAFFIC_COLOR,
)
from roadside.envs.highway.coordinates import (
    POLYGON_STEP,
    RoadPolygons,
    road_coordinates,
    road_polygons,
    road_sections,
)
from roadside.envs.highway.env import OPTION_KEYS, HighwayRoad
from roadside.envs.highway.geometry import (
    RoadShape,
    build_network,
    centre_lanes,
    mirror_lane,
    mirror_network,
    mirror_pose,
)
from roadside.envs.highway.render import (
    OBS_VIEW,
    RENDER_VIEW,
    SUPERSAMPLE,
    WINDOW_FALLBACK,
    ViewRenderer,
    ViewSpec,
    camera_matrix,
)

__all__ = [
    "ARC_ANGLE", "ARC_RADIUS", "CENTRE_LANE", "CRASH_PENALTY", "DASH_LENGTH", "DASH_PERIOD", "DT",
    "EDGE_LINE_OFFSET", "EGO_COLOR", "FPS", "FRAME_PENALTY", "GRASS_COLOR", "LANE_COUNT",
    "LANE_WIDTH", "MARKING_COLOR", "MARKING_WIDTH", "MAX_ACCELERATION", "MAX_BRAKING",
    "MAX_STEERING", "OBS_VIEW", "OFF_ROAD_PENALTY", "OPTION_KEYS", "POLYGON_STEP",
    "PROGRESS_REWARD", "RENDER_VIEW", "ROAD_COLOR", "ROAD_HALF_WIDTH", "ROAD_LENGTH",
    "ROAD_NAMES", "ROAD_NODES", "SPEED_BAR_FULL", "START_S", "STRAIGHT_IN", "STRAIGHT_OUT",
    "SUPERSAMPLE", "TRAFFIC_COLOR", "WINDOW_FALLBACK", "HighwayRoad", "RoadPolygons",
    "RoadShape", "ViewRenderer", "ViewSpec", "build_network", "centre_lanes", "camera_matrix", "mirror_lane",
    "mirror_network", "mirror_pose", "road_coordinates", "road_polygons", "road_sections",
]
