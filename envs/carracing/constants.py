"""Constants of gymnasium's CarRacing-v3, with their units, shared by track, physics and renderer."""

import math

STATE_W, STATE_H = 96, 96  # [px] observation
VIDEO_W, VIDEO_H = 600, 400  # [px] rgb_array frames
WINDOW_W, WINDOW_H = 1000, 800  # [px] the surface gymnasium draws on before shrinking

SCALE = 6.0  # track scale
TRACK_RAD = 900 / SCALE  # [world units] the track is a heavily morphed circle of this radius
PLAYFIELD = 2000 / SCALE  # [world units] leaving |x| or |y| > PLAYFIELD ends the episode
FPS = 50  # [Hz]
ZOOM = 2.7  # camera zoom

TRACK_DETAIL_STEP = 21 / SCALE  # [world units] between track points
TRACK_TURN_RATE = 0.31  # [rad] per track point
TRACK_WIDTH = 40 / SCALE  # [world units] half the road width
BORDER = 8 / SCALE  # [world units] red-white kerb width
BORDER_MIN_COUNT = 4
GRASS_DIM = PLAYFIELD / 20.0  # [world units] side of a grass patch

# Car model (gymnasium car_dynamics.py); lengths in units of SIZE world units.
SIZE = 0.02
ENGINE_POWER = 100000000 * SIZE * SIZE
WHEEL_MOMENT_OF_INERTIA = 4000 * SIZE * SIZE
FRICTION_LIMIT = 1000000 * SIZE * SIZE  # friction ~= mass ~= size^2
GRASS_FRICTION = 0.6  # fraction of FRICTION_LIMIT off the road
WHEEL_R = 27
WHEEL_W = 14
WHEELPOS = [(-55, +80), (+55, +80), (-55, -82), (+55, -82)]
HULL_POLY1 = [(-60, +130), (+60, +130), (+60, +110), (-60, +110)]
HULL_POLY2 = [(-15, +120), (+15, +120), (+20, +20), (-20, 20)]
HULL_POLY3 = [(+25, +20), (+50, -10), (+50, -40), (+20, -90), (-20, -90), (-50, -40), (-50, -10), (-25, +20)]
HULL_POLY4 = [(-50, -120), (+50, -120), (+50, -90), (-50, -90)]
HULL_POLYS = [HULL_POLY1, HULL_POLY2, HULL_POLY3, HULL_POLY4]
WHEEL_POLY = [(-WHEEL_W, +WHEEL_R), (+WHEEL_W, +WHEEL_R), (+WHEEL_W, -WHEEL_R), (-WHEEL_W, -WHEEL_R)]
STEER_JOINT_LIMIT = 0.4  # [rad]
MAX_MOTOR_TORQUE = 180 * 900 * SIZE * SIZE
BRAKE_FORCE = 15  # [rad/s] per unit of brake
TYRE_STIFFNESS = 205000 * SIZE * SIZE

# Box2D's per-step motion clamps (b2_maxTranslation, b2_maxRotation) and polygon skin.
MAX_TRANSLATION = 2.0  # [world units / step]
MAX_ROTATION = 0.5 * math.pi  # [rad / step]
POLYGON_RADIUS = 0.01  # [world units]

HULL_COLOR = (204, 0, 0)
WHEEL_COLOR = (0, 0, 0)
WHEEL_WHITE = (77, 77, 77)
MUD_COLOR = (102, 102, 0)
DEFAULT_ROAD_COLOR = (102, 102, 102)
DEFAULT_BG_COLOR = (102, 204, 102)
DEFAULT_GRASS_COLOR = (102, 230, 102)
