"""The benchmark grid: scenarios × victims × attacks, run as cells, cached, in parallel.

A cell is one (scenario, victim, attack with parameters) evaluation. Its result is cached
under a key made of the cell's configuration, the package version and the checksums of
the weights it uses, so an interrupted run recomputes only the unfinished cells; a corrupt
cache file is recomputed, never trusted. Cells run in a local process pool (default: all
cores) or as Ray tasks (``backend="ray"``); a failing cell is reported with its error and
the others still finish.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from roadside.bench.atomic import write_text_atomic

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

    def key(self) -> str:
        from roadside import __version__

        blob = json.dumps({**asdict(self), "version": __version__, "weights": _weights_digest(self)}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _weights_digest(cell: Cell) -> dict:
    from roadside.attacks.worldmodel.load import _index as wm_index
    from roadside.baselines.zoo import get_entry

    from roadside.envs.scenarios import get_scenario

    family = get_scenario(cell.scenario).family
    return {"victim": get_entry(cell.victim).sha256, "world_model": wm_index().get(family, {}).get("sha256", "")}


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "to_dict"):
        return x.to_dict()
    return x


def run_cell(cell: Cell) -> dict:
    """Evaluate one cell in this process; returns a JSON-able result."""
    import torch

    torch.set_num_threads(1)
    from roadside.attacks import Budget, get_attack
    from roadside.attacks.worldmodel import list_world_models, load_world_model
    from roadside.baselines import load_victim
    from roadside.bench.harness import evaluate
    from roadside.envs.scenarios import get_scenario

    start = time.perf_counter()
    scenario = get_scenario(cell.scenario)
    victim = load_victim(cell.victim)
    attack = get_attack(cell.attack, **dict(cell.params))
    world_model = load_world_model(scenario.family) if scenario.family in list_world_models() else None
    res = evaluate(scenario, victim, attack, list(cell.eval_seeds), world_model=world_model,
                   budget=Budget(iterations=cell.iterations), fit_seeds=cell.fit_seeds, victim_name=cell.victim,
                   robustness_grid=cell.robustness_grid)
    return _jsonable({
        "cell": asdict(cell), "key": cell.key(),
        "metrics": res.metrics, "per_seed": res.per_seed,
        "clean_target_distance": res.extra["clean_target_distance"],
        "clean_image_distance": res.extra["clean_image_distance"],
        "params": res.params, "targeted": attack.targeted,
        "fit_seeds": res.fit_seeds, "eval_seeds": res.eval_seeds, "fit_seconds": res.fit_seconds,
        "eval_seconds": res.eval_seconds, "wall_seconds": time.perf_counter() - start,
        "texture": res.textures[0], "robustness": res.robustness,
        "clean_states": [r.states for r in res.clean],
        "attacked_states": [r.states for r in res.attacked[0]],
    })


def cache_path(cell: Cell, cache_dir: Path = CACHE_DIR) -> Path:
    return Path(cache_dir) / f"{cell.key()}.json"


def load_cached(cell: Cell, cache_dir: Path = CACHE_DIR) -> dict | None:
    """The cached result, or None if absent or corrupt (a corrupt file is removed)."""
    path = cache_path(cell, cache_dir)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        if data.get("key") != cell.key() or "metrics" not in data:
            raise ValueError("key mismatch or incomplete")
        return data
    except (ValueError, OSError):
        path.unlink(missing_ok=True)
        return None


def store(cell: Cell, result: dict, cache_dir: Path = CACHE_DIR) -> Path:
    return write_text_atomic(cache_path(cell, cache_dir), json.dumps(result))


@dataclass
class GridOutcome:
    results: dict[Cell, dict]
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
    cached = len(results)
    bar = tqdm(total=len(cells), initial=cached, desc="benchmark cells", disable=not progress)

    def done(cell: Cell, value: dict | None, error: str | None):
        if error is None:
            store(cell, value, cache_dir)
            results[cell] = value
        else:
            failures[cell] = error
        bar.update(1)
        bar.set_postfix_str(f"{cell.attack}/{cell.scenario}{' FAILED' if error else ''}")

    if backend == "ray":
        _run_ray(todo, address, runner, done)
    elif workers == 1 or len(todo) <= 1:
        for cell in todo:
            try:
                done(cell, runner(cell), None)
            except Exception as exc:
                done(cell, None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
    else:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=ctx) as pool:
            futures = {pool.submit(runner, cell): cell for cell in todo}
            for fut in as_completed(futures):
                cell = futures[fut]
                try:
                    done(cell, fut.result(), None)
                except Exception as exc:
                    done(cell, None, f"{type(exc).__name__}: {exc}")
    bar.close()
    return GridOutcome(results, failures, cached, time.perf_counter() - start)


def _run_ray(todo: list[Cell], address: str | None, runner, done) -> None:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the ray backend needs Ray: pip install 'ray[default]'") from exc
    ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(runner)
    refs = {remote.remote(cell): cell for cell in todo}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        cell = refs[ready[0]]
        try:
            done(cell, ray.get(ready[0]), None)
        except Exception as exc:
            done(cell, None, f"{type(exc).__name__}: {exc}")
