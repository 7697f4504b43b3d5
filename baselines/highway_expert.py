"""The privileged highway expert as the baselines use it (the victims' teacher). The driver
lives in the envs layer (:mod:`roadside.envs.highway.driver`), where the scenarios' warm-up
calls it; this module re-exports it.
"""

from __future__ import annotations

from roadside.envs.highway.driver import HighwayExpert

__all__ = ["HighwayExpert"]
