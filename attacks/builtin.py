"""Importing this module registers the built-in attacks."""

from roadside.attacks import random_noise, targeted, untargeted  # noqa: F401
