"""The cell cache: one JSON file per cell, named by its key, so an interrupted grid resumes.

The key (``Cell.key``) already holds the weights' checksums, the code and the numerics
profile, so a file is served only to what computed it. A file that does not parse, or that
carries another key or no metrics, is removed and recomputed, never trusted; so is one that
lacks a registered metric (a plugin's, registered after the cell was computed: the key names
roadside's code, not another package's). Files are written atomically, so a killed run
leaves no half-written entry.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from roadside.bench.cell import Cell
from roadside.bench.metric_registry import select_metrics
from roadside.bench.results import CellResult, is_cell_result
from roadside.envs.scenarios import get_scenario
from roadside.files import write_text_atomic

CACHE_DIR = Path(os.environ.get("ROADSIDE_CACHE", Path.home() / ".cache" / "roadside" / "cells"))


def cache_path(cell: Cell, cache_dir: Path = CACHE_DIR) -> Path:
    return Path(cache_dir) / f"{cell.key()}.json"


def load_cached(cell: Cell, cache_dir: Path = CACHE_DIR):
    """The cached result (a ``CellResult``, or the plain dict a test runner cached), or None
    if absent or corrupt (a corrupt file is removed)."""
    path = cache_path(cell, cache_dir)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        if data.get("key") != cell.key() or "metrics" not in data:
            raise ValueError("key mismatch or incomplete")
        if not is_cell_result(data):
            return data
        result = CellResult.from_dict(data)
        if lacks_a_metric(result):
            raise ValueError("computed before a metric was registered")
        return result
    except (ValueError, OSError, TypeError):
        path.unlink(missing_ok=True)
        return None


def lacks_a_metric(result: CellResult) -> bool:
    """Whether a registered metric that applies to the cell's scenario is missing from it."""
    try:
        mined = get_scenario(result.cell.scenario).oracle_distance is not None
    except KeyError:  # a scenario this install does not know: nothing to compare with
        return False
    return any(m.name not in result.per_seed for m in select_metrics(result.family, oracle=mined))


def cached_cells(cells: Iterable[Cell], cache_dir: Path | None = None) -> list[Cell]:
    """The cells whose results are in the cache (valid ones: a corrupt file does not count),
    so that a run stopped part way can be recorded as far as it got (``--cached-only``)."""
    return [c for c in cells if load_cached(c, CACHE_DIR if cache_dir is None else cache_dir) is not None]


def store(cell: Cell, result, cache_dir: Path = CACHE_DIR) -> Path:
    value = result.to_dict() if hasattr(result, "to_dict") else result
    return write_text_atomic(cache_path(cell, cache_dir), json.dumps(value))
