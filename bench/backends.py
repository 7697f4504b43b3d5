"""Where a grid's units run: in this process, in a local process pool, or as Ray tasks.

Every backend has one method, ``run(units, runner, unit_done, bars)``: it runs each unit
through ``execute.run_unit`` (in a worker, or here) and hands its outcome to
``unit_done(unit, outcome)`` as it finishes, and feeds the per-cell ``bars`` (None: no
progress). A worker that dies fails every cell of its unit and the others still run, so
the grid above sees one protocol whichever backend ``pick_backend`` chose.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from contextlib import ExitStack
from multiprocessing.managers import SyncManager
from dataclasses import dataclass
from typing import Protocol

from roadside.bench.cell import Cell
from roadside.bench.execute import Outcome, run_unit
from roadside.bench.progress import CellBars, DirectSink
from roadside.numerics import VARIABLE, profile

BACKENDS = ("local", "ray")
UnitDone = Callable[[list[Cell], Outcome], None]


class Backend(Protocol):
    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        """Run every unit, calling ``unit_done`` with each one's outcome as it finishes."""


def check_backend(name: str) -> None:
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; accepted: {', '.join(map(repr, BACKENDS))}")


def pick_backend(name: str, workers: int | None, address: str | None, n_units: int,
                 isolated: bool = False) -> Backend:
    """``"ray"``: Ray tasks. ``"local"``: a process pool, or this process itself when there is
    one worker or at most one unit (no pool to start, and a debugger sees the cell). A runner
    that starts processes of its own (``isolated``: ``isolation.IsolatedRunner``) needs no pool:
    its units run in threads of this process, each waiting on its fit worker and referee."""
    check_backend(name)
    if name == "ray":
        return RayTasks(address, workers)
    if workers == 1 or n_units <= 1:
        return InProcess()
    if isolated:
        return Threads(workers)
    return ProcessPool(workers)


def _lost(unit: list[Cell], exc: BaseException) -> Outcome:
    """The outcome of a unit whose worker died: every cell of it failed."""
    return [(None, f"{type(exc).__name__}: {exc}")] * len(unit)


@dataclass(frozen=True)
class InProcess:
    """Every unit here, one after another."""

    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        sink = DirectSink(bars) if bars is not None else None
        for unit in units:
            unit_done(unit, run_unit(runner, unit, sink))


@dataclass(frozen=True)
class Threads:
    """``workers`` units at a time in threads of this process, for runners whose work is in
    child processes (the fit worker and referee): the threads only wait on them."""

    workers: int | None = None

    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        lock = threading.Lock()
        sink = _LockedSink(DirectSink(bars), lock) if bars is not None else None
        with ThreadPoolExecutor(max_workers=self.workers or os.cpu_count()) as pool:
            futures = {pool.submit(run_unit, runner, unit, sink): unit for unit in units}
            for fut in as_completed(futures):
                unit = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:
                    outcome = _lost(unit, exc)
                with lock:
                    unit_done(unit, outcome)


@dataclass(frozen=True)
class _LockedSink:
    sink: DirectSink
    lock: threading.Lock

    def put(self, msg) -> None:
        with self.lock:
            self.sink.put(msg)


@dataclass(frozen=True)
class ProcessPool:
    """A local pool of ``workers`` processes (None: every core), started by "spawn": each worker
    a fresh interpreter, with no threads or locks forked from this one."""

    workers: int | None = None

    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        ctx = multiprocessing.get_context("spawn")
        with ExitStack() as stack:
            sink = None
            if bars is not None:  # closed in reverse: the pool, then the pump (drained), then the manager
                sink = stack.enter_context(progress_manager(ctx)).Queue()
                stack.callback(bars.pump(sink))
            pool = stack.enter_context(worker_pool(ctx, self.workers or os.cpu_count()))
            futures = {pool.submit(run_unit, runner, unit, sink): unit for unit in units}
            for fut in as_completed(futures):
                unit = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # the worker died: every cell of its batch failed
                    outcome = _lost(unit, exc)
                unit_done(unit, outcome)


def worker_pool(ctx, workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers end when this process does, however it ends: a ``kill`` of
    a run (SIGTERM or SIGKILL) runs none of its cleanup, and without this its workers went on
    fitting textures that nobody would collect (a cell is cached only when it completes, so
    nothing half-written is lost when they stop)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=die_with_parent, initargs=(os.getpid(),))


def progress_manager(ctx) -> SyncManager:
    """``ctx.Manager()`` (the server of the progress queue) started with the workers' parent
    watch, so that it too ends with a killed run instead of idling on as an orphan."""
    manager = SyncManager(ctx=ctx)
    manager.start(die_with_parent, (os.getpid(),))
    return manager


def die_with_parent(parent: int, every: float = 1.0) -> None:
    """Watch, from a daemon thread, that ``parent`` is still this process's parent; end this
    process the moment it is not (an orphan is handed to another parent)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(every)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


@dataclass(frozen=True)
class RayTasks:
    """Each unit a Ray task. ``workers`` caps the tasks in flight (on a cluster too); a local
    instance this starts gets that many CPUs (``None``: every core), so ``--workers 1, 2, 4``
    are 1, 2 and 4 local Ray workers. An instance already running is used as it is."""

    address: str | None = None
    workers: int | None = None

    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        try:
            import ray  # lazy: ray is optional
        except ImportError as exc:
            raise RuntimeError("the ray backend needs Ray: pip install 'ray[default]'") from exc
        if not ray.is_initialized():
            self._start(ray)
        sink, halt = None, (lambda: None)
        if bars is not None and units:
            from ray.util.queue import Queue  # lazy: ray is optional

            sink = Queue()
            halt = bars.pump(sink)
        remote = ray.remote(run_unit)
        waiting = list(units)
        refs: dict = {}

        def submit() -> None:
            while waiting and (self.workers is None or len(refs) < self.workers):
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
                    outcome = _lost(unit, exc)
                unit_done(unit, outcome)
                submit()
        finally:
            halt()

    def _start(self, ray) -> None:
        cpus = {"num_cpus": self.workers} if self.address is None and self.workers is not None else {}
        # every worker, on a cluster too, runs this run's numerics profile
        ray.init(address=self.address, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {VARIABLE: profile()}}, **cpus)
