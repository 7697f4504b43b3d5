"""The built-in env families, registered on ``import roadside`` (which imports this package).

Each family is one module here: its ``register_family`` call, whose references are
``"module:attribute"`` strings imported on first use, so that registering costs nothing
and loads neither gymnasium nor torch (a module inside the env's own package would: its
``__init__`` imports the env). The thesis's CarRacing registers first (the default family,
and the first in every table), the highway second; every other module of this package
registers after them, in name order, so a new built-in family is one module dropped here
plus its data (see ``docs/extending.md``).
"""

from __future__ import annotations

import importlib
import pkgutil

from roadside.envs.families.carracing import CARRACING, SCENARIO_FILE
from roadside.envs.families.highway import HIGHWAY

__all__ = ["CARRACING", "HIGHWAY", "SCENARIO_FILE"]

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")  # a no-op for the two above
