"""Moved to :mod:`roadside.envs.observation` (temporary alias for the training scripts)."""
from roadside.envs.observation import *  # noqa: F401,F403
from roadside.envs.observation import STACK, grayscale  # noqa: F401
