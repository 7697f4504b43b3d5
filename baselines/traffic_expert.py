"""The privileged traffic driver as the baselines use it (the traffic victims' teacher). It
lives in the envs layer (:mod:`roadside.envs.highway_traffic.driver`), where the scenarios'
warm-up calls it; this module re-exports it.
"""

from __future__ import annotations

from roadside.envs.highway_traffic.driver import TrafficExpert

__all__ = ["TrafficExpert"]
