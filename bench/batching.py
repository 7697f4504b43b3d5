"""Which cells run together, and in what order: batch keys, batches, the scheduling cost.

Cells that differ only in their scenario fit side by side in one batch (``harness.evaluate_batch``),
at most ``DEFAULT_BATCH`` fits, so one lockstep pass serves them all. Units run longest first
(``expected_cost``), so the last tasks of a pool are short and no worker finishes alone.
"""

from __future__ import annotations

import math

from roadside.attacks.card import attack_card
from roadside.bench.cell import Cell
from roadside.bench.harness import default_fit_seeds

DEFAULT_BATCH = 16  # fits of a batch at most: past it the lockstep pass gains little (docs/speed.md)


def batch_key(cell: Cell) -> tuple:
    """What cells must share to be fitted as one batch: everything but the scenario (and the
    family, through the victim). A cell with a seconds budget is a batch of its own, as K fits
    side by side would share its clock. The fits of a batch keep the rungs of one ladder."""
    if cell.budget_seconds is not None:
        return ("alone", cell)
    return (cell.victim, cell.attack, cell.params, cell.eval_seeds, cell.fit_seeds, cell.iterations,
            cell.robustness_grid, cell.budget_victim_frames, cell.ladder())


def _fits_per_cell(cell: Cell) -> int:
    if cell.fit_seeds is not None:
        return max(1, int(cell.fit_seeds))
    try:
        return max(1, default_fit_seeds(attack_card(cell.attack)))
    except Exception:  # an unknown attack fails in its worker, with its error
        return 1


def batches(cells: list[Cell], batch: int | None, workers: int) -> list[list[Cell]]:
    """Group cells by ``batch_key`` into batches of at most ``batch`` fits (a cell's fit seeds
    stay together; ``None``: ``DEFAULT_BATCH`` fits, fewer where that keeps every worker
    busy), in order. ``batch=1``: every cell alone, as before batching."""
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ValueError(f"batch={batch!r} is not accepted; expected an integer >= 1 (fits per batch)")
    groups: dict[tuple, list[Cell]] = {}
    for cell in cells:
        groups.setdefault(batch_key(cell), []).append(cell)
    out = []
    for group in groups.values():
        fits = _fits_per_cell(group[0])
        size = max(1, (batch if batch is not None else DEFAULT_BATCH) // fits)
        if batch is None:  # no batch so large that a worker idles
            size = min(size, max(1, math.ceil(len(group) / max(1, workers))))
        out.extend(group[i: i + size] for i in range(0, len(group), size))
    return out


def expected_cost(cell: Cell) -> float:
    """Rough relative cost, for scheduling only: optimising attacks first, by budget."""
    try:
        optimises = bool(attack_card(cell.attack).iterates)
    except Exception:  # an unknown attack fails in its worker, with its error
        optimises = False
    iterations = dict(cell.params).get("iterations", cell.iterations)
    return (float(iterations) if optimises else 0.0) * (1 + cell.robustness_grid)
