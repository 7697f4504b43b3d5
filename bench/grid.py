"""The benchmark grid: scenarios × victims × attacks, run as cells, cached, in parallel.

A cell is one (scenario, victim, attack with parameters) evaluation. Its result is cached
under a key made of the cell's configuration, the package version and the checksums of
the weights it uses, so an interrupted run recomputes only the unfinished cells; a corrupt
cache file is recomputed, never trusted. Cells run in a local process pool (default: all
cores) or as Ray tasks (``backend="ray"``); a failing cell is reported with its error and
the others still finish. Under the overall bar, every running cell has a bar of its own
(fit iterations, then evaluation rollouts), fed from the workers through a queue.
"""

from __future__ import annotations

import hashlib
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
from dataclasses import asdict, dataclass
from pathlib import Path

from roadside.bench.results import CellResult, is_cell_result, jsonable
from roadside.files import write_text_atomic

CACHE_DIR = Path(os.environ.get("ROADSIDE_CACHE", Path.home() / ".cache" / "roadside" / "cells"))


@dataclass(frozen=True)
class Cell:
    scenario: str
    victim: str
    attack: str
    params: tuple = ()  # sorted (name, value) pairs: cells are hashable and order-free
    eval_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    fit_seeds: int | None = None  # None: the attack's own default (10 for random)
    iterations: int = 1000
    robustness_grid: int = 0
    budget_seconds: float | None = None  # None: unlimited
    budget_victim_frames: int | None = None  # None: unlimited

    def config(self) -> dict:
        """The cell's fields, without the budget limits that are unset (so a cell without them
        keeps the key it always had)."""
        d = asdict(self)
        for k in ("budget_seconds", "budget_victim_frames"):
            if d[k] is None:
                d.pop(k)
        return d

    def budget(self):
        from roadside.attacks import Budget

        return Budget(iterations=self.iterations,
                      seconds=math.inf if self.budget_seconds is None else self.budget_seconds,
                      victim_frames=math.inf if self.budget_victim_frames is None else self.budget_victim_frames)

    def key(self) -> str:
        from roadside import __version__

        blob = json.dumps({**self.config(), "version": __version__, "weights": _weights_digest(self)}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _weights_digest(cell: Cell) -> dict:
    return {"victim": victim_sha256(cell.victim), "world_model": world_model_sha256(cell.scenario)}


def victim_sha256(victim: str) -> str:
    from roadside.baselines.zoo import get_entry

    return get_entry(victim).sha256


def world_model_sha256(scenario: str) -> str:
    """The sha256 of the world model of the scenario's family ("" where it has none)."""
    from roadside.attacks.worldmodel.load import _index as wm_index
    from roadside.envs.scenarios import get_scenario

    name = get_scenario(scenario).family_spec.world_model
    return wm_index().get(name, {}).get("sha256", "") if name else ""


def run_cell(cell: Cell, report: Callable[[str, int, int], None] | None = None) -> CellResult:
    """Evaluate one cell in this process. ``report(stage, done, total)`` hears of its progress."""
    import torch

    torch.set_num_threads(1)
    from roadside.attacks import get_attack
    from roadside.attacks.worldmodel import list_world_models, load_world_model
    from roadside.baselines import load_victim
    from roadside.bench.harness import evaluate
    from roadside.bench.provenance import git_commit
    from roadside.envs.scenarios import get_scenario

    start = time.perf_counter()
    commit = git_commit()  # before computing: the code this process imported
    scenario = get_scenario(cell.scenario)
    family = scenario.family_spec
    victim = load_victim(cell.victim)
    attack = get_attack(cell.attack, **dict(cell.params))
    wm_name = family.world_model
    world_model = load_world_model(wm_name) if wm_name and wm_name in list_world_models() else None
    res = evaluate(scenario, victim, attack, list(cell.eval_seeds), world_model=world_model,
                   budget=cell.budget(), fit_seeds=cell.fit_seeds, victim_name=cell.victim,
                   robustness_grid=cell.robustness_grid, report=report)
    return CellResult(
        cell=jsonable(cell.config()), key=cell.key(), family=family.name,
        victim_sha256=victim_sha256(cell.victim), world_model_sha256=world_model_sha256(cell.scenario),
        params=jsonable(res.params), targeted=bool(attack.targeted),
        metrics=jsonable(res.metrics), per_seed=jsonable(res.per_seed),
        clean={"target_distance": jsonable(res.extra["clean_target_distance"]),
               "image_distance": jsonable(res.extra["clean_image_distance"])},
        fit_seeds=list(res.fit_seeds), eval_seeds=list(res.eval_seeds), fit_seconds=list(res.fit_seconds),
        eval_seconds=float(res.eval_seconds), wall_seconds=time.perf_counter() - start,
        git_commit=commit,  # the code that computed it; a cached cell keeps it
        textures=[jsonable(t) for t in res.textures], robustness=jsonable(res.robustness),
        clean_states=[jsonable(r.states) for r in res.clean],
        attacked_states=[[jsonable(r.states) for r in runs] for runs in res.attacked],
        fit_iterations=list(res.fit_iterations), fit_losses=[list(x) for x in res.fit_losses],
        fit_compute=jsonable(res.fit_compute),
    )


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


@dataclass
class GridOutcome:
    results: dict[Cell, CellResult]
    failures: dict[Cell, str]
    cached: int
    seconds: float


def run_grid(cells: Iterable[Cell], workers: int | None = None, backend: str = "local", address: str | None = None,
             cache_dir: Path = CACHE_DIR, progress: bool = True,
             runner: Callable[[Cell], dict] = run_cell) -> GridOutcome:
    """Run every cell not already cached; failures are collected, not raised."""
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

    if backend == "ray":
        _run_ray(todo, address, runner, done, bars if progress else None)
    elif workers == 1 or len(todo) <= 1:
        sink = _Direct(bars) if progress else None
        for cell in todo:
            try:
                done(cell, _run_reporting(runner, cell, sink), None)
            except Exception as exc:
                done(cell, None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
    else:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with ExitStack() as stack:
            sink = None
            if progress:  # closed in reverse: the pool, then the pump (drained), then the manager
                sink = stack.enter_context(ctx.Manager()).Queue()
                stack.callback(bars.pump(sink))
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=ctx))
            futures = {pool.submit(_run_reporting, runner, cell, sink): cell for cell in todo}
            for fut in as_completed(futures):
                cell = futures[fut]
                try:
                    done(cell, fut.result(), None)
                except Exception as exc:
                    done(cell, None, f"{type(exc).__name__}: {exc}")
    bar.close()
    return GridOutcome(results, failures, cached, time.perf_counter() - start)


class _Direct:
    """A sink for cells run in this process: straight into the bars."""

    def __init__(self, bars: CellBars):
        self.bars = bars

    def put(self, msg) -> None:
        self.bars.update(*msg)


def _run_ray(todo: list[Cell], address: str | None, runner, done, bars: CellBars | None) -> None:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the ray backend needs Ray: pip install 'ray[default]'") from exc
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    sink, halt = None, (lambda: None)
    if bars is not None and todo:
        from ray.util.queue import Queue

        sink = Queue()
        halt = bars.pump(sink)
    remote = ray.remote(_run_reporting)
    refs = {remote.remote(runner, cell, sink): cell for cell in todo}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            cell = refs[ready[0]]
            try:
                done(cell, ray.get(ready[0]), None)
            except Exception as exc:
                done(cell, None, f"{type(exc).__name__}: {exc}")
    finally:
        halt()
