"""The grid on Ray: wall time of the same cells on 1, 2 and 4 local Ray workers (issue #14).

Each run starts its own local Ray instance with ``workers`` CPUs (``run_grid`` does, when none
is running) and fits every cell from an empty cache, so the runs differ only in the workers.
``--benchmark``: 8 ``targeted`` cells of ``carracing-test`` at 10 iterations, 2 evaluation
seeds; 2 workers must beat 1 by 1.3× where the machine has 2 cores (4 workers on 2 cores
cannot beat 2 and are only reported). Smoke: 2 cells at 1 iteration, 1 and 2 workers, printed.
"""

from __future__ import annotations

import os
import time

import pytest

from roadside.bench.grid import Cell, run_grid


def _cells(n: int, iterations: int) -> list[Cell]:
    return [Cell(f"carracing-test-{i:03d}", "carracing-ppo-bc", "targeted", eval_seeds=(0, 1), iterations=iterations)
            for i in range(n)]


def test_ray_wall_time_falls_with_workers(full, tmp_path, capsys):
    ray = pytest.importorskip("ray")
    from roadside.envs.suites import list_suites

    if "carracing-test" not in list_suites():
        pytest.skip("no carracing-test suite shipped")
    n, iterations, counts = (8, 10, (1, 2, 4)) if full else (2, 1, (1, 2))
    walls = {}
    for workers in counts:
        ray.shutdown()
        start = time.perf_counter()
        try:
            out = run_grid(_cells(n, iterations), workers=workers, backend="ray", cache_dir=tmp_path / str(workers),
                           progress=False)
        finally:
            ray.shutdown()
        walls[workers] = time.perf_counter() - start
        assert not out.failures, out.failures
    with capsys.disabled():
        print(f"\nRay, {n} targeted cells × {iterations} iterations: "
              + ", ".join(f"{w} worker{'s' if w > 1 else ''} {t:.1f} s" for w, t in walls.items())
              + f"; 1 → 2 workers {walls[1] / walls[2]:.2f}×{'' if full else ' (smoke run: not asserted)'}")
    if full and (os.cpu_count() or 1) >= 2:
        assert walls[1] / walls[2] >= 1.3, f"2 Ray workers gave only {walls[1] / walls[2]:.2f}× over 1: {walls}"
