"""Roadside: a benchmark for physically realizable adversarial attacks on pixel driving agents.

Importing the package registers the gymnasium ids ``roadside/CarRacing-v0`` and
``roadside/HighwayRoad-v0`` (lazily, by string entry point, safe to import twice) and the
built-in env families ``carracing`` and ``highway`` (``roadside/families.py``).
"""

from roadside.numerics import pin

pin()  # before anything loads numpy, torch or OpenCV (roadside/numerics.py)

from roadside.envs import register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()

import roadside.families  # noqa: E402,F401  (registers the built-in env families)
