"""gymnasium's CarRacing-v3 re-implemented: track, physics, contacts, renderer, env."""

from roadside.envs.carracing.env import CarRacing

__all__ = ["CarRacing"]
