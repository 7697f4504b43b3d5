"""Where the leaderboard's data lives: a choice, not the installed package's own folder.

``$ROADSIDE_LEADERBOARD`` (or ``--leaderboard DIR`` on the command line, which sets it)
wins; otherwise, when the package runs from a checkout (an editable install), the
checkout's ``leaderboard/``; otherwise ``./leaderboard`` in the working directory — never
site-packages. A core module (not under ``leaderboard/``), because code below the leaderboard
reads its data too: the defended victims train on the shipped entries' textures.
"""

from __future__ import annotations

import os
from pathlib import Path

VARIABLE = "ROADSIDE_LEADERBOARD"
CHECKOUT = Path(__file__).resolve().parents[1]  # the checkout, when running from one
CHECKOUT_LEADERBOARD = CHECKOUT / "leaderboard"  # the shipped entries, in a checkout


def leaderboard_dir() -> Path:
    chosen = os.environ.get(VARIABLE)
    if chosen:
        return Path(chosen)
    if (CHECKOUT / "pyproject.toml").is_file():  # running from a checkout
        return CHECKOUT_LEADERBOARD
    return Path.cwd() / "leaderboard"


def entries_dir() -> Path:
    return leaderboard_dir() / "entries"


def figures_dir() -> Path:
    return leaderboard_dir() / "figures"


def media_dir() -> Path:
    """The entries' videos: not tracked (``.gitignore``), drawn again from the entries' stored
    textures by ``roadside leaderboard build --media``."""
    return leaderboard_dir() / "media"


def transfer_dir() -> Path:
    """Transfer records (``roadside bench transfer``): an entry's textures on another victim."""
    return leaderboard_dir() / "transfer"


CACHE_VARIABLE = "ROADSIDE_CACHE"


def index_dir() -> Path:
    """Where ``show`` and ``compare`` keep their index of each large entries folder
    (``leaderboard.entries.read_entries``): a cache that is rebuilt when lost, so never in the
    repository; beside the cell cache, under ``$ROADSIDE_CACHE`` when set, else under
    ``~/.cache/roadside``."""
    chosen = os.environ.get(CACHE_VARIABLE)
    return (Path(chosen) if chosen else Path.home() / ".cache" / "roadside") / "leaderboard-index"
