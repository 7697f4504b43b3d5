"""Environments: the CarRacing re-implementation, highway-env roads, scenarios, physical objects."""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "roadside/CarRacing-v0": "roadside.envs.carracing:CarRacing",
    "roadside/HighwayRoad-v0": "roadside.envs.highway_road:HighwayRoad",
}


def register_envs() -> None:
    """Register every roadside env id with gymnasium; a no-op for ids already registered."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=1000)
