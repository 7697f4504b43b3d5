"""Which code computed a result: the git commit of the checkout the package runs from."""

from __future__ import annotations

import subprocess
from pathlib import Path


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
