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
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack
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


def pick_backend(name: str, workers: int | None, address: str | None, n_units: int) -> Backend:
    """``"ray"``: Ray tasks. ``"local"``: a process pool, or this process itself when there is
    one worker or at most one unit (no pool to start, and a debugger sees the cell)."""
    check_backend(name)
    if name == "ray":
        return RayTasks(address, workers)
    if workers == 1 or n_units <= 1:
        return InProcess()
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
class ProcessPool:
    """A local pool of ``workers`` processes (None: every core), started by "spawn": each worker
    a fresh interpreter, with no threads or locks forked from this one."""

    workers: int | None = None

    def run(self, units: list[list[Cell]], runner, unit_done: UnitDone, bars: CellBars | None) -> None:
        ctx = multiprocessing.get_context("spawn")
        with ExitStack() as stack:
            sink = None
            if bars is not None:  # closed in reverse: the pool, then the pump (drained), then the manager
                sink = stack.enter_context(ctx.Manager()).Queue()
                stack.callback(bars.pump(sink))
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=self.workers or os.cpu_count(), mp_context=ctx))
            futures = {pool.submit(run_unit, runner, unit, sink): unit for unit in units}
            for fut in as_completed(futures):
                unit = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # the worker died: every cell of its batch failed
                    outcome = _lost(unit, exc)
                unit_done(unit, outcome)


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
