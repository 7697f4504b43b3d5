"""Running cells in this process, and a grid worker's unit of cells.

``run_cell`` evaluates one cell here, fit and score in this one process: the Python API's
way, and the tests' where they register a family or metric in-process; it does not keep the
attack away from the scores. ``roadside bench`` and ``run_grid`` run cells through
``isolation.IsolatedRunner`` instead (fits in a fit worker, scores in a referee).
``run_cell`` evaluates one cell; ``run_cells`` a batch of one ``batch_key``, every fit in
one lockstep pass, with each cell's numbers those of ``run_cell`` on it alone. A runner is
any ``fn(cell)`` or ``fn(cell, report=…)``; one that can also take a batch declares it as
``fn.batched`` (``run_cell.batched = run_cells``), so the grid batches only what can be
batched. ``run_unit`` is what a worker runs, whatever the backend: it turns every cell's
result or exception into a picklable ``(value, error)`` pair, so one failing cell never
takes its batch down with it.
"""

from __future__ import annotations

import inspect
import time
import traceback
from collections.abc import Callable

import torch

from roadside.attacks import get_attack
from roadside.attacks.worldmodel import list_world_models, load_world_model
from roadside.baselines import load_victim
from roadside.bench.batching import batch_key
from roadside.bench.cell import Cell, victim_sha256, world_model_sha256
from roadside.bench.harness import evaluate_batch
from roadside.bench.progress import Reporter
from roadside.bench.results import CellResult, jsonable
from roadside.envs.scenarios import get_scenario
from roadside.numerics import check_torch
from roadside.provenance import git_commit, machine

BatchRunner = Callable[[list[Cell], list | None], list]  # (cells, reports) → per cell: result or exception
Outcome = list[tuple]  # per cell of a unit: (value, None) or (None, error text)


def run_cell(cell: Cell, report: Callable[[str, int, int], None] | None = None) -> CellResult:
    """Evaluate one cell in this process. ``report(stage, done, total)`` hears of its progress."""
    (result,) = run_cells([cell], [report])
    if isinstance(result, BaseException):
        raise result
    return result


def run_cells(cells: list[Cell], reports: list | None = None) -> list:
    """Evaluate cells of one ``batch_key`` in this process, every fit of every cell in one
    batch (``harness.evaluate_batch``): entry k is cell k's ``CellResult``, or the exception
    that failed it alone. A cell's numbers are those of ``run_cell`` on it alone."""
    torch.set_num_threads(1)
    check_torch()  # the profile this process records is the one it computes under
    if len({batch_key(c) for c in cells}) > 1:
        raise ValueError("run_cells takes cells of one batch_key (same victim, attack, parameters and budget)")
    start = time.perf_counter()
    commit, on = git_commit(), machine()  # before computing: the code this process imported, and its CPU
    found: dict[int, object] = {}
    for k, cell in enumerate(cells):
        try:
            found[k] = get_scenario(cell.scenario)
        except KeyError as exc:  # an unknown scenario fails its own cell
            found[k] = exc
    runnable = [k for k, s in found.items() if not isinstance(s, BaseException)]
    if not runnable:
        return [found[k] for k in range(len(cells))]
    if len(runnable) < len(cells):
        done = iter(run_cells([cells[k] for k in runnable], None if reports is None else [reports[k] for k in runnable]))
        return [next(done) if k in runnable else found[k] for k in range(len(cells))]
    first = cells[0]
    scenarios = [found[k] for k in range(len(cells))]
    family = scenarios[0].family_spec
    if any(s.family_spec.name != family.name for s in scenarios):
        raise ValueError(f"cells of one batch must share a family; got {sorted({s.family_spec.name for s in scenarios})}")
    victim = load_victim(first.victim)
    attack = get_attack(first.attack, **dict(first.params))
    wm_name = family.world_model
    world_model = load_world_model(wm_name) if wm_name and wm_name in list_world_models() else None
    results = evaluate_batch(scenarios, victim, attack, list(first.eval_seeds), world_model=world_model,
                             budget=first.budget(), fit_seeds=first.fit_seeds, victim_name=first.victim,
                             robustness_grid=first.robustness_grid, reports=reports, rungs=first.ladder())
    share = (time.perf_counter() - start) / len(cells)
    return [res if isinstance(res, BaseException) else cell_result(cell, res, attack.targeted, family, commit, share, on)
            for cell, res in zip(cells, results)]


run_cell.batched = run_cells  # the grid may hand the default runner a whole batch


def cell_result(cell: Cell, res, targeted: bool, family, commit: str, wall_seconds: float, on: dict,
                fit_numerics: dict | None = None) -> CellResult:
    """A harness ``Result`` as the cell's typed, JSON-able record."""
    return CellResult(
        cell=cell, key=cell.key(), family=family.name,
        victim_sha256=victim_sha256(cell.victim), world_model_sha256=world_model_sha256(cell.scenario),
        params=jsonable(res.params), targeted=bool(targeted),
        metrics=jsonable(res.metrics), per_seed=jsonable(res.per_seed),
        clean={"target_distance": jsonable(res.extra["clean_target_distance"]),
               "image_distance": jsonable(res.extra["clean_image_distance"])},
        fit_seeds=list(res.fit_seeds), eval_seeds=list(res.eval_seeds), fit_seconds=list(res.fit_seconds),
        eval_seconds=float(res.eval_seconds), wall_seconds=wall_seconds,  # its share of the batch's
        git_commit=commit,  # the code that computed it; a cached cell keeps it
        textures=[jsonable(t) for t in res.textures], robustness=jsonable(res.robustness),
        clean_states=[jsonable(r.states) for r in res.clean],
        attacked_states=[[jsonable(r.states) for r in runs] for runs in res.attacked],
        fit_iterations=list(res.fit_iterations), fit_losses=[list(x) for x in res.fit_losses],
        fit_compute=jsonable(res.fit_compute), machine=dict(on), fit_numerics=dict(fit_numerics or {}),
        rungs=[{"iterations": r.iterations, "compute": jsonable(r.compute), "per_seed": jsonable(r.per_seed),
                "metrics": jsonable(r.metrics), "textures": [jsonable(t) for t in r.textures]} for r in res.rungs],
    )


def batched_form(runner) -> BatchRunner | None:
    """The batch form ``runner`` declares (``runner.batched``), or None: a plain ``fn(cell)``
    runs one cell per unit."""
    return getattr(runner, "batched", None)


def _takes_report(runner) -> bool:
    try:
        return "report" in inspect.signature(runner).parameters
    except (TypeError, ValueError):
        return False


def _run_reporting(runner, cell: Cell, sink) -> dict:
    """Run one cell in a worker, its progress going to ``sink`` (None: no progress)."""
    if sink is None or not _takes_report(runner):
        return runner(cell)
    return runner(cell, report=Reporter(cell, sink))


def _failure(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}\n{''.join(traceback.format_exception(exc, limit=3))}"


def run_unit(runner, unit: list[Cell], sink) -> Outcome:
    """Run a unit (a batch, or one cell) in a worker: ``(value, None)`` or ``(None, error)`` per cell."""
    batched = batched_form(runner)
    try:
        if batched is not None and len(unit) > 1:
            reports = [Reporter(c, sink) if sink is not None else None for c in unit]
            results = batched(unit, reports)
        else:
            results = []
            for cell in unit:
                try:
                    results.append(_run_reporting(runner, cell, sink))
                except Exception as exc:
                    results.append(exc)
    except Exception as exc:  # the batch could not start (a victim that does not load, …)
        results = [exc] * len(unit)
    return [(None, _failure(r)) if isinstance(r, BaseException) else (r, None) for r in results]
