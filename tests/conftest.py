"""Shared test set-up: the test folder's helper modules are importable by name."""

import roadside  # noqa: F401  (first: pins the numerics profile before a test module imports torch)

import os  # noqa: E402
import sys  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # gymnasium's reference CarRacing imports pygame


import pytest

_PROCESS_VARIABLES = ("ROADSIDE_LEADERBOARD", "ROADSIDE_SCENARIOS", "ROADSIDE_CACHE", "ROADSIDE_PLUGINS",
                      "ROADSIDE_FIT_NUMERICS")  # the last two: --plugin and --fit-numerics set them


@pytest.fixture(autouse=True)
def _restore_roadside_variables():
    """CLI commands set ``$ROADSIDE_LEADERBOARD`` / ``$ROADSIDE_SCENARIOS`` for their own
    process (so that worker processes see them); in the test process that would leak into
    every later test, so each test gets them back as they were."""
    saved = {k: os.environ.get(k) for k in _PROCESS_VARIABLES}
    yield
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
