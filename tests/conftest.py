"""Shared test set-up: the test folder's helper modules are importable by name."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # gymnasium's reference CarRacing imports pygame
