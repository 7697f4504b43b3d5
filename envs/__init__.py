"""Environments: the CarRacing re-implementation, highway-env roads, env families, scenarios,
physical objects.

Public names: ``Family``, ``register_family``, ``get_family``, ``list_families``;
``Scenario``, ``register_scenario``, ``load_scenario_file``, ``get_scenario``,
``list_scenarios`` (imported lazily, so ``import roadside.envs`` stays cheap).
"""

from __future__ import annotations

import importlib

ENV_IDS = {
    "roadside/CarRacing-v0": "roadside.envs.carracing:CarRacing",
    "roadside/HighwayRoad-v0": "roadside.envs.highway:HighwayRoad",
}

_LAZY = {
    "Family": "family", "VictimTest": "family", "register_family": "family", "get_family": "family",
    "list_families": "family",
    "Scenario": "scenarios", "register_scenario": "scenarios", "load_scenario_file": "scenarios",
    "get_scenario": "scenarios", "list_scenarios": "scenarios",
}
__all__ = ["ENV_IDS", "register_envs", *_LAZY]


def register_envs(gym=None) -> None:
    """Register every roadside env id with gymnasium (``ENV_IDS``, and every registered
    family's ``entry_point``); a no-op for ids already registered. ``import roadside`` calls it
    as gymnasium loads (``roadside.import_hooks``); a family registered later with an entry
    point registers its id itself (``register_family``)."""
    if gym is None:
        import gymnasium as gym  # lazy: importing roadside.envs must not load gymnasium
    import roadside.envs.families  # noqa: F401  (the built-in families, whose entry points follow)
    from roadside.envs.family import registered
    ids = dict(ENV_IDS)
    ids.update({f.env_id: f.entry_point for f in registered().values() if f.entry_point})
    for env_id, entry_point in ids.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=1000)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"roadside.envs.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'roadside.envs' has no attribute {name!r}")
