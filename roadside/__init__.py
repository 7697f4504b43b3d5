"""Roadside: a benchmark for physically realizable adversarial attacks on pixel driving agents.

Importing the package puts the process under the numerics profile (``roadside/numerics.py``),
registers the built-in env families ``carracing`` and ``highway`` (``envs/families/``), and
registers the gymnasium ids ``roadside/CarRacing-v0`` and ``roadside/HighwayRoad-v0`` as soon
as gymnasium is imported (now, if it already is): ``import roadside`` itself loads neither
gymnasium nor torch, so that the command line starts fast.
"""

from roadside.numerics import pin

pin()  # before anything loads numpy, torch or OpenCV (roadside/numerics.py)

from roadside.envs import register_envs  # noqa: E402
from roadside.import_hooks import after_import  # noqa: E402

__version__ = "0.1.0"

after_import("gymnasium", register_envs)

import roadside.envs.families  # noqa: E402,F401  (registers the built-in env families)
