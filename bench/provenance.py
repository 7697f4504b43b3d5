"""Which code computed a result, and on what: the git commit of the checkout the package
runs from, and the machine traits that decide its floats (``machine``).

Read once per process, at its first use (``run_cell`` asks before it computes), so that a
long-lived worker names the commit whose code it imported even when commits land while it
runs; ``+dirty`` marks a checkout whose tracked files differed from that commit.
"""

from __future__ import annotations

import subprocess
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def git_commit() -> str:
    here = Path(__file__).parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                                cwd=here).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, check=True, cwd=here).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


@lru_cache(maxsize=1)
def machine() -> dict:
    """What decides a result's floats beyond the code: torch and OpenCV pick their kernels by
    the CPU's vector instructions, so the same seed gives bit-identical numbers only where
    these match (the AVX2 machine of 2026-12-17 and the one that recorded the thesis entries differ in the
    4th digit of a distance)."""
    import platform

    import cv2
    import numpy as np
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(), "torch": torch.__version__,
            "opencv": cv2.__version__, "numpy": np.__version__}
