"""The harness: clean and attacked rollouts, the metrics, the grid of runs and its cells.

Public names (imported lazily): ``evaluate`` (one scenario × victim × attack),
``Cell`` / ``run_grid`` / ``run_cell`` (the grid), ``CellResult`` (a cell's typed result),
``Selection`` / ``select_cells`` (which cells a run computes).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "evaluate": "harness", "Result": "harness", "run_window": "harness",
    "Cell": "grid", "run_grid": "grid", "run_cell": "grid",
    "CellResult": "results",
    "Selection": "selection", "select_cells": "selection",
}
__all__ = list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"roadside.bench.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'roadside.bench' has no attribute {name!r}")
