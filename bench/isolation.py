"""The referee apart from the attacker: each batch of cells is fitted in a fit worker and
scored in a referee, two fresh processes that share nothing but data.

- The **fit worker** (``python -m roadside.bench.fit_worker``) may import attack code (the
  built-ins, entry-point plugins, ``$ROADSIDE_PLUGINS``). It loads its own victim, world model
  and scenarios, fits under the fits' numerics (``native`` by default, ``--fit-numerics``),
  and writes plain data: per cell a JSON file and an ``.npz`` (``fit_data.FitRecord``).
- The **referee** (``python -m roadside.bench.referee``) runs with ``$ROADSIDE_REFEREE`` set, so
  the attack registry refuses to load any plugin there; it checks the weights' checksums as it
  loads them, reads the textures with ``allow_pickle=False``, and computes every number a cell
  records (clean and attacked windows, metrics, rungs, the robustness grid) under the score's
  numerics (pinned by default), then confirms that no attack plugin module was imported.

Nothing an attack does in its process (hooks on its victim, edited weights, patched roadside
functions, torch flags, environment variables, RNGs) reaches the referee, which starts from a
fresh interpreter. The fits are cached apart from the scores (``<cache>/fits/``), so a run
stopped between the two scores without refitting. The parent, this process, never imports
attack code either: it knows attacks by their cards (``roadside.attacks.card``).

This isolates Python-level tampering, not a hostile program: a fit worker runs as the same
user and could write files. Run untrusted submissions in a container (``docs/submitting.md``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from roadside import numerics
from roadside.attacks import registry
from roadside.attacks.card import attack_card
from roadside.attacks.registry import PLUGINS_VARIABLE, REFEREE_VARIABLE
from roadside.bench.cell import Cell
from roadside.bench.fit_data import FitDataError, FitRecord
from roadside.bench.results import CellResult, jsonable
from roadside.envs.scenarios import get_scenario

PROGRESS = "@@roadside-progress "  # a child's progress line on its stdout: PROGRESS + JSON
Report = Callable[[str, int, int], None]


class ChildError(RuntimeError):
    """A fit worker or referee that ended without its output."""


@dataclass(frozen=True)
class IsolatedRunner:
    """The grid's default runner: ``runner(cell)`` for one cell, ``runner.batched(cells)`` for
    cells of one batch key; each cell's entry is its ``CellResult`` or the exception that
    failed it alone. ``cache_dir``: where fits are kept (``<cache_dir>/fits``; None: nowhere);
    ``fit_threads``: torch threads of each fit worker (the cores over the grid's workers)."""

    cache_dir: Path | None = None
    fit_threads: int = 1

    def __call__(self, cell: Cell, report: Report | None = None) -> CellResult:
        (result,) = self.batched([cell], [report])
        if isinstance(result, BaseException):
            raise result
        return result

    def batched(self, cells: list[Cell], reports: list | None = None) -> list:
        reports = list(reports) if reports is not None else [None] * len(cells)
        start = time.perf_counter()
        fits: dict[int, FitRecord | BaseException] = {}
        for k, cell in enumerate(cells):
            cached = self._cached_fit(cell)
            if cached is not None:
                fits[k] = cached
        todo = [k for k in range(len(cells)) if k not in fits]
        if todo:
            fits.update(zip(todo, self._fit([cells[k] for k in todo], [reports[k] for k in todo])))
        fit_seconds = time.perf_counter() - start
        scorable = [k for k in range(len(cells)) if isinstance(fits[k], FitRecord) and fits[k].error is None]
        out: dict[int, object] = {k: fits[k] if isinstance(fits[k], BaseException) else FitFailed(fits[k].error)
                                  for k in range(len(cells)) if k not in scorable}
        if scorable:
            scored = score([cells[k] for k in scorable], [fits[k] for k in scorable], [reports[k] for k in scorable])
            out.update(zip(scorable, scored))
        share = (time.perf_counter() - start) / len(cells)
        return [_with_share(out[k], share, fit_seconds / len(cells)) for k in range(len(cells))]

    def _fit_dir(self) -> Path | None:
        return None if self.cache_dir is None else Path(self.cache_dir) / "fits"

    def _cached_fit(self, cell: Cell) -> FitRecord | None:
        folder, key = self._fit_dir(), cell.fit_key()
        if folder is None or not (folder / f"{key}.json").exists():
            return None
        try:
            record = FitRecord.load(folder / key)
            if record.fit_key != key or record.error is not None:
                raise FitDataError("another cell's fit, or a failed one")
            return record.check(get_scenario(cell.scenario).object_shape, _n_fits(cell))
        except FitDataError:  # a corrupt or stale fit is refitted, never trusted
            for suffix in (".json", ".npz"):
                (folder / f"{key}{suffix}").unlink(missing_ok=True)
            return None

    def _fit(self, cells: list[Cell], reports: list) -> list:
        """Fit the cells in one fit worker; per cell its checked ``FitRecord`` or the error."""
        with tempfile.TemporaryDirectory(prefix="roadside-fit-") as tmp:
            request = {"cells": [c.config() for c in cells], "fit_keys": [c.fit_key() for c in cells],
                       "out": tmp, "threads": int(self.fit_threads),
                       "cards": _cards(cells)}
            env = numerics.child_environment(numerics.fit_profile())
            env.pop(REFEREE_VARIABLE, None)
            try:
                files = [f for f in {own_file(c.attack) for c in cells} if f]
            except LookupError as exc:
                return [exc] * len(cells)
            if files:  # attacks this process registered from a file: the fit worker imports that file
                env[PLUGINS_VARIABLE] = os.pathsep.join([*filter(None, env.get(PLUGINS_VARIABLE, "").split(os.pathsep)),
                                                         *files])
            t0 = time.perf_counter()
            try:
                run_child("roadside.bench.fit_worker", request, env, reports, Path(tmp))
            except ChildError as exc:
                return [exc] * len(cells)
            worker_seconds = time.perf_counter() - t0
            out = []
            for k, cell in enumerate(cells):
                try:
                    record = FitRecord.load(Path(tmp) / f"cell{k}")
                    if record.fit_key != cell.fit_key():
                        raise FitDataError(f"the fit worker returned fit {record.fit_key} for cell {cell.fit_key()}")
                    record = record.check(get_scenario(cell.scenario).object_shape, _n_fits(cell))
                    record = FitRecord(record.fit_key, record.fits, record.error,
                                       {**record.numerics, "worker_seconds": worker_seconds})
                except FitDataError as exc:
                    out.append(exc)
                    continue
                if record.error is None and self._fit_dir() is not None:
                    record.save(self._fit_dir() / cell.fit_key())
                out.append(record)
            return out


def own_file(attack: str) -> str | None:
    """The file of an attack this process registered itself (``register_attack`` in a script or
    a notebook's imported module), for the fit worker to import; None for a built-in or a
    plugin (the fit worker finds those). ``LookupError`` if the class cannot be imported by
    file (defined in ``__main__`` or inside a function)."""
    cls = registry.registered().get(attack)
    if cls is None or attack in registry.BUILTINS:
        return None
    module = sys.modules.get(cls.__module__)
    path = getattr(module, "__file__", None)
    if cls.__module__ == "__main__" or path is None or "<locals>" in cls.__qualname__:
        raise LookupError(f"attack {attack!r} ({cls.__module__}.{cls.__qualname__}) is registered in this process "
                          "only, where no fit worker can import it: put the class at the top level of a file and "
                          "pass --plugin FILE (or $ROADSIDE_PLUGINS), or fit in this process with "
                          "roadside.bench.execute.run_cell / harness.evaluate")
    return str(Path(path).resolve())


class FitFailed(RuntimeError):
    """A cell whose fits raised in the fit worker (its message is the worker's traceback)."""


def _cards(cells: list[Cell]) -> dict:
    """The cells' attack cards as JSON, handed to a child so that it need not describe plugins."""
    return {c.attack: attack_card(c.attack).to_record() for c in cells}


def _n_fits(cell: Cell) -> int:
    return int(cell.fit_seeds) if cell.fit_seeds is not None else int(attack_card(cell.attack).fit_seeds)


def _with_share(result, share: float, fit_share: float):
    """A cell's wall seconds: its share of the batch's (fit worker and referee, as measured here)."""
    if isinstance(result, CellResult):
        import dataclasses  # lazy: only a finished cell is rebuilt

        return dataclasses.replace(result, wall_seconds=share,
                                   fit_numerics={**result.fit_numerics, "fit_phase_seconds": fit_share})
    return result


def score(cells: list[Cell], fits: list[FitRecord], reports: list | None = None) -> list:
    """Score fitted cells in one referee: per cell its ``CellResult`` or the error."""
    reports = list(reports) if reports is not None else [None] * len(cells)
    with tempfile.TemporaryDirectory(prefix="roadside-score-") as tmp:
        for k, record in enumerate(fits):
            record.save(Path(tmp) / f"fit{k}")
        request = {"cells": [c.config() for c in cells], "fits": tmp, "out": tmp,
                   "cards": _cards(cells)}
        env = {**numerics.child_environment(numerics.profile()), REFEREE_VARIABLE: "1"}
        try:
            run_child("roadside.bench.referee", request, env, reports, Path(tmp))
            answer = json.loads((Path(tmp) / "scores.json").read_text())
        except (ChildError, OSError, ValueError) as exc:
            return [exc if isinstance(exc, ChildError) else ChildError(f"the referee's output: {exc}")] * len(cells)
        out = []
        for item in answer["cells"]:
            if item.get("error") is not None:
                out.append(RefereeFailed(item["error"]))
            else:
                out.append(CellResult.from_dict(item["result"]))
        return out


class RefereeFailed(RuntimeError):
    """A cell the referee could not score (its message is the referee's traceback)."""


def run_child(module: str, request: dict, env: dict, reports: list, folder: Path) -> None:
    """Run ``python -m module REQUEST`` with ``request`` as a JSON file, feeding its progress
    lines to ``reports`` (by cell index); raise ``ChildError`` with the tail of its stderr
    if it fails."""
    path = folder / "request.json"
    path.write_text(json.dumps(jsonable({**request, "parent": os.getpid()})))
    log = folder / "stderr.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", module, str(path)], stdout=subprocess.PIPE, stderr=err,
                                stdin=subprocess.DEVNULL, env=env, text=True, bufsize=1)
        try:
            for line in proc.stdout:
                if not line.startswith(PROGRESS):
                    continue  # an attack's own prints
                try:
                    k, stage, done, total = json.loads(line[len(PROGRESS):])
                    if 0 <= int(k) < len(reports) and reports[int(k)] is not None:
                        reports[int(k)](str(stage), int(done), int(total))
                except (ValueError, TypeError):
                    continue
            code = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
    if code != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-12:]
        raise ChildError(f"{module} exited with {code}:\n" + "\n".join(tail))


def child_main(run: Callable[[dict, Callable[[int], Report]], None]) -> None:
    """The child's side: read the request, watch the parent, run, exit 0 (or print and exit 1)."""
    from roadside.bench.backends import die_with_parent  # lazy: only children watch a parent

    request = json.loads(Path(sys.argv[1]).read_text())
    die_with_parent(int(request["parent"]))

    def report_of(k: int) -> Report:
        last = [0.0]

        def report(stage: str, done: int, total: int) -> None:  # at most five lines a second, and the last
            now = time.monotonic()
            if done >= total or now - last[0] > 0.2:
                last[0] = now
                print(PROGRESS + json.dumps([k, stage, done, total]), flush=True)
        return report

    run(request, report_of)
