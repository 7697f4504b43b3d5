"""The benchmark grid: scenarios × victims × attacks, run as cells, cached, in parallel.

A cell is one (scenario, victim, attack with parameters) evaluation. Its result is cached
under a key made of the cell's configuration, the checksums of the weights it uses, the
code's commit and the numerics profile, so an interrupted run recomputes only the unfinished cells; a corrupt
cache file is recomputed, never trusted. Cells run in a local process pool (default: all
cores) or as Ray tasks (``backend="ray"``); a failing cell is reported with its error and
the others still finish. Under the overall bar, every running cell has a bar of its own
(fit iterations, then evaluation rollouts), fed from the workers through a queue.

This module is the orchestration and the entry point; each part has its own module, and
the names callers use are importable from here: the cache (``cache``), batching and
scheduling (``batching``), progress (``progress``), running cells (``execute``) and the
backends that run them (``backends``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from roadside.bench.backends import check_backend, pick_backend
from roadside.bench.batching import DEFAULT_BATCH, batch_key, batches, expected_cost
from roadside.bench.cache import CACHE_DIR, cache_path, cached_cells, load_cached, store
from roadside.bench.cell import Cell, victim_sha256, world_model_sha256
from roadside.bench.execute import batched_form, run_cell, run_cells
from roadside.bench.isolation import IsolatedRunner
from roadside.bench.progress import CellBars, label
from roadside.bench.results import CellResult

__all__ = [
    "Cell", "run_grid", "run_cell", "run_cells", "GridOutcome", "batches", "batch_key", "DEFAULT_BATCH",
    "CACHE_DIR", "cache_path", "load_cached", "cached_cells", "store", "label", "CellBars",
    "victim_sha256", "world_model_sha256",
]


@dataclass
class GridOutcome:
    results: dict[Cell, CellResult]
    failures: dict[Cell, str]
    cached: int
    seconds: float


def run_grid(cells: Iterable[Cell], workers: int | None = None, backend: str = "local", address: str | None = None,
             cache_dir: Path = CACHE_DIR, progress: bool = True,
             runner: Callable[[Cell], dict] | None = None, batch: int | None = None) -> GridOutcome:
    """Run every cell not already cached; failures are collected, not raised.

    The default runner (``runner=None``) is ``isolation.IsolatedRunner``: each unit's fits in a
    fit worker, its scores in a referee, the fits cached under ``cache_dir/fits``. A runner
    given here (a test's double, ``execute.run_cell`` to fit and score in the workers) runs as
    it is.

    With a runner that declares a batch form (``runner.batched``, as the default ``run_cell``
    does), cells that share a ``batch_key`` are fitted in batches (``batches``; ``batch``: fits
    per batch, ``1``: one cell at a time), each batch a task of the pool or of Ray; every cell
    is still cached, reported and failed on its own. Any other runner gets one cell per task."""
    check_backend(backend)
    cells = list(dict.fromkeys(cells))
    start = time.perf_counter()
    results: dict[Cell, dict] = {}
    failures: dict[Cell, str] = {}
    todo = []
    for cell in cells:
        hit = load_cached(cell, cache_dir)
        if hit is not None:
            results[cell] = hit
        else:
            todo.append(cell)
    todo.sort(key=expected_cost, reverse=True)  # longest first: the pool's last cells are short
    n_workers = workers or os.cpu_count() or 1
    isolated = runner is None
    if isolated:  # each fit worker gets the cores the grid's workers leave it
        runner = IsolatedRunner(cache_dir, fit_threads=max(1, (os.cpu_count() or 1) // n_workers))
    units = batches(todo, batch, n_workers) if batched_form(runner) else [[c] for c in todo]
    units.sort(key=lambda unit: sum(map(expected_cost, unit)), reverse=True)
    cached = len(results)
    bar = tqdm(total=len(cells), initial=cached, desc="benchmark cells", disable=not progress, position=0)
    bars = CellBars(todo, progress)

    def done(cell: Cell, value: dict | None, error: str | None):
        bars.finish(cell)
        if error is None:
            store(cell, value, cache_dir)
            results[cell] = value
        else:
            failures[cell] = error
        bar.update(1)
        bar.set_postfix_str(f"{label(cell)}{' FAILED' if error else ''}")

    def unit_done(unit: list[Cell], outcome) -> None:
        for cell, (value, error) in zip(unit, outcome):
            done(cell, value, error)

    pick_backend(backend, workers, address, len(units), isolated).run(units, runner, unit_done,
                                                                      bars if progress else None)
    bar.close()
    return GridOutcome(results, failures, cached, time.perf_counter() - start)
