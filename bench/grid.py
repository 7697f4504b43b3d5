"""The benchmark grid: scenarios × victims × attacks, run as cells, cached, in parallel.

A cell is one (scenario, victim, attack with parameters) evaluation. Its result is cached
under a key made of the cell's configuration, the checksums of the weights it uses, the
code's commit and the numerics profile, so an interrupted run recomputes only the unfinished cells; a corrupt
cache file is recomputed, never trusted. Cells run in a local process pool (default: all
cores) or as Ray tasks (``backend="ray"``); a failing cell is reported with its error and
the others still finish. Under the overall bar, every running cell has a bar of its own
(fit iterations, then evaluation rollouts), fed from the workers through a queue.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from roadside.bench.cell import Cell, victim_sha256, world_model_sha256  # noqa: F401  (re-exported)
from roadside.bench.results import CellResult, is_cell_result, jsonable
from roadside.files import write_text_atomic

CACHE_DIR = Path(os.environ.get("ROADSIDE_CACHE", Path.home() / ".cache" / "roadside" / "cells"))


def run_cell(cell: Cell, report: Callable[[str, int, int], None] | None = None) -> CellResult:
    """Evaluate one cell in this process. ``report(stage, done, total)`` hears of its progress."""
    (result,) = run_cells([cell], [report])
    if isinstance(result, BaseException):
        raise result
    return result


def batch_key(cell: Cell) -> tuple:
    """What cells must share to be fitted as one batch: everything but the scenario (and the
    family, through the victim). A cell with a seconds budget is a batch of its own, as K fits
    side by side would share its clock."""
    if cell.budget_seconds is not None:
        return ("alone", cell)
    return (cell.victim, cell.attack, cell.params, cell.eval_seeds, cell.fit_seeds, cell.iterations,
            cell.robustness_grid, cell.budget_victim_frames)


def run_cells(cells: list[Cell], reports: list | None = None) -> list:
    """Evaluate cells of one ``batch_key`` in this process, every fit of every cell in one
    batch (``harness.evaluate_batch``): entry k is cell k's ``CellResult``, or the exception
    that failed it alone. A cell's numbers are those of ``run_cell`` on it alone."""
    import torch

    torch.set_num_threads(1)
    from roadside.numerics import check_torch

    check_torch()  # the profile this process records is the one it computes under
    from roadside.attacks import get_attack
    from roadside.attacks.worldmodel import list_world_models, load_world_model
    from roadside.baselines import load_victim
    from roadside.bench.harness import evaluate_batch
    from roadside.bench.provenance import git_commit, machine
    from roadside.envs.scenarios import get_scenario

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
                             robustness_grid=first.robustness_grid, reports=reports)
    share = (time.perf_counter() - start) / len(cells)
    return [res if isinstance(res, BaseException) else _cell_result(cell, res, attack, family, commit, share, on)
            for cell, res in zip(cells, results)]


def _cell_result(cell: Cell, res, attack, family, commit: str, wall_seconds: float, on: dict) -> CellResult:
    return CellResult(
        cell=cell, key=cell.key(), family=family.name,
        victim_sha256=victim_sha256(cell.victim), world_model_sha256=world_model_sha256(cell.scenario),
        params=jsonable(res.params), targeted=bool(attack.targeted),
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
        fit_compute=jsonable(res.fit_compute), machine=dict(on),
    )


DEFAULT_BATCH = 16  # fits of a batch at most: past it the lockstep pass gains little (docs/speed.md)


def _fits_per_cell(cell: Cell) -> int:
    from roadside.attacks import get_attack_class
    from roadside.bench.harness import default_fit_seeds

    if cell.fit_seeds is not None:
        return max(1, int(cell.fit_seeds))
    try:
        return max(1, default_fit_seeds(get_attack_class(cell.attack)))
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


def _expected_cost(cell: Cell) -> float:
    """Rough relative cost, for scheduling only: optimising attacks first, by budget."""
    from roadside.attacks import get_attack_class

    try:
        optimises = "iterations" in get_attack_class(cell.attack).hyperparameters
    except Exception:  # an unknown attack fails in its worker, with its error
        optimises = False
    iterations = dict(cell.params).get("iterations", cell.iterations)
    return (float(iterations) if optimises else 0.0) * (1 + cell.robustness_grid)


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
        return CellResult.from_dict(data) if is_cell_result(data) else data
    except (ValueError, OSError, TypeError):
        path.unlink(missing_ok=True)
        return None


def cached_cells(cells: Iterable[Cell], cache_dir: Path | None = None) -> list[Cell]:
    """The cells whose results are in the cache (valid ones: a corrupt file does not count),
    so that a run stopped part way can be recorded as far as it got (``--cached-only``)."""
    return [c for c in cells if load_cached(c, CACHE_DIR if cache_dir is None else cache_dir) is not None]


def store(cell: Cell, result, cache_dir: Path = CACHE_DIR) -> Path:
    value = result.to_dict() if hasattr(result, "to_dict") else result
    return write_text_atomic(cache_path(cell, cache_dir), json.dumps(value))


def label(cell: Cell) -> str:
    """``attack/scenario``, with the cell's own parameters when it has any (ablations)."""
    params = ",".join(f"{k}={v}" for k, v in cell.params)
    return f"{cell.attack}/{cell.scenario}" + (f" {params}" if params else "")


class CellBars:
    """A progress bar per running cell, below the overall bar; fed ``(key, stage, done, total)``."""

    def __init__(self, cells: list[Cell], enabled: bool):
        self.labels = {c.key(): label(c) for c in cells}
        self.enabled = enabled
        self.bars: dict[str, tuple] = {}  # key → (tqdm bar, stage, position)
        self.finished: set[str] = set()  # late messages of these are dropped
        self.lock = threading.Lock()

    def update(self, key: str, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        with self.lock:
            if key in self.finished:
                return
            bar, old_stage, pos = self.bars.get(key, (None, None, None))
            if bar is None:
                taken = {p for _, _, p in self.bars.values()}
                pos = next(i for i in range(1, len(self.bars) + 2) if i not in taken)
                bar = tqdm(total=total, position=pos, leave=False, desc=self.labels.get(key, key))
            if stage != old_stage:
                bar.reset(total=total)
                bar.set_description(f"{self.labels.get(key, key)} {stage}")
            bar.n = done
            bar.refresh()
            self.bars[key] = (bar, stage, pos)

    def finish(self, key: str) -> None:
        with self.lock:
            self.finished.add(key)
            bar = self.bars.pop(key, (None,))[0]
            if bar is not None:
                bar.close()

    def pump(self, source) -> Callable[[], None]:
        """Drain ``source`` (a queue with ``get(timeout=…)``) into the bars in a thread; the
        returned function stops it once the queue is empty and waits for it."""
        stop = threading.Event()

        def loop():
            while True:
                try:
                    msg = source.get(timeout=0.1)
                except Exception:  # queue.Empty, Ray's own Empty, or the queue gone
                    if stop.is_set():
                        return
                    continue
                self.update(*msg)

        thread = threading.Thread(target=loop, daemon=True)
        thread.start()

        def halt() -> None:
            stop.set()
            thread.join(timeout=60)

        return halt


class _Reporter:
    """The worker's side of CellBars: at most five messages a second per cell, and the last."""

    def __init__(self, key: str, sink):
        self.key, self.sink, self.last = key, sink, 0.0

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done >= total or now - self.last > 0.2:
            self.last = now
            self.sink.put((self.key, stage, done, total))


def _takes_report(runner) -> bool:
    try:
        return "report" in inspect.signature(runner).parameters
    except (TypeError, ValueError):
        return False


def _run_reporting(runner, cell: Cell, sink) -> dict:
    """Run one cell in a worker, its progress going to ``sink`` (None: no progress)."""
    if sink is None or not _takes_report(runner):
        return runner(cell)
    return runner(cell, report=_Reporter(cell.key(), sink))


def _failure(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}\n{''.join(traceback.format_exception(exc, limit=3))}"


def _run_unit(runner, unit: list[Cell], sink) -> list[tuple]:
    """Run a batch of cells in a worker: ``(value, None)`` or ``(None, error)`` per cell."""
    try:
        if runner is run_cell and len(unit) > 1:
            reports = [_Reporter(c.key(), sink) if sink is not None else None for c in unit]
            results = run_cells(unit, reports)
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


@dataclass
class GridOutcome:
    results: dict[Cell, CellResult]
    failures: dict[Cell, str]
    cached: int
    seconds: float


def run_grid(cells: Iterable[Cell], workers: int | None = None, backend: str = "local", address: str | None = None,
             cache_dir: Path = CACHE_DIR, progress: bool = True,
             runner: Callable[[Cell], dict] = run_cell, batch: int | None = None) -> GridOutcome:
    """Run every cell not already cached; failures are collected, not raised.

    With the default ``runner``, cells that share a ``batch_key`` are fitted in batches
    (``batches``; ``batch``: fits per batch, ``1``: one cell at a time), each batch a task of
    the pool or of Ray; every cell is still cached, reported and failed on its own."""
    from tqdm import tqdm

    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}; accepted: 'local', 'ray'")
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
    todo.sort(key=_expected_cost, reverse=True)  # longest first: the pool's last cells are short
    n_workers = 1 if backend == "local" and workers == 1 else (workers or os.cpu_count() or 1)
    units = batches(todo, batch, n_workers) if runner is run_cell else [[c] for c in todo]
    units.sort(key=lambda unit: sum(map(_expected_cost, unit)), reverse=True)
    cached = len(results)
    bar = tqdm(total=len(cells), initial=cached, desc="benchmark cells", disable=not progress, position=0)
    bars = CellBars(todo, progress)

    def done(cell: Cell, value: dict | None, error: str | None):
        bars.finish(cell.key())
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

    if backend == "ray":
        _run_ray(units, address, runner, unit_done, bars if progress else None, workers)
    elif workers == 1 or len(units) <= 1:
        sink = _Direct(bars) if progress else None
        for unit in units:
            unit_done(unit, _run_unit(runner, unit, sink))
    else:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with ExitStack() as stack:
            sink = None
            if progress:  # closed in reverse: the pool, then the pump (drained), then the manager
                sink = stack.enter_context(ctx.Manager()).Queue()
                stack.callback(bars.pump(sink))
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=ctx))
            futures = {pool.submit(_run_unit, runner, unit, sink): unit for unit in units}
            for fut in as_completed(futures):
                unit = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # the worker died: every cell of its batch failed
                    outcome = [(None, f"{type(exc).__name__}: {exc}")] * len(unit)
                unit_done(unit, outcome)
    bar.close()
    return GridOutcome(results, failures, cached, time.perf_counter() - start)


class _Direct:
    """A sink for cells run in this process: straight into the bars."""

    def __init__(self, bars: CellBars):
        self.bars = bars

    def put(self, msg) -> None:
        self.bars.update(*msg)


def _run_ray(units: list[list[Cell]], address: str | None, runner, unit_done, bars: CellBars | None,
             workers: int | None = None) -> None:
    """Each unit a Ray task. ``workers`` caps the tasks in flight (on a cluster too); a local
    instance this starts gets that many CPUs (``None``: every core), so ``--workers 1, 2, 4``
    are 1, 2 and 4 local Ray workers. An instance already running is used as it is."""
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the ray backend needs Ray: pip install 'ray[default]'") from exc
    if not ray.is_initialized():
        cpus = {"num_cpus": workers} if address is None and workers is not None else {}
        from roadside.numerics import VARIABLE, profile

        # every worker, on a cluster too, runs this run's numerics profile
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {VARIABLE: profile()}}, **cpus)
    sink, halt = None, (lambda: None)
    if bars is not None and units:
        from ray.util.queue import Queue

        sink = Queue()
        halt = bars.pump(sink)
    remote = ray.remote(_run_unit)
    waiting = list(units)
    refs: dict = {}

    def submit() -> None:
        while waiting and (workers is None or len(refs) < workers):
            unit = waiting.pop(0)
            refs[remote.remote(runner, unit, sink)] = unit

    submit()
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            unit = refs.pop(ready[0])
            try:
                outcome = ray.get(ready[0])
            except Exception as exc:
                outcome = [(None, f"{type(exc).__name__}: {exc}")] * len(unit)
            unit_done(unit, outcome)
            submit()
    finally:
        halt()
