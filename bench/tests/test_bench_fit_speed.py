"""What fitting apart on fast kernels buys: the same cells run twice through the grid, each
from an empty cache, fits pinned (``--fit-numerics pinned``: the kernels every score uses, and
row-wise exact batches, as every fit ran before fit workers) against the default (native
kernels, batched losses); scores stay pinned in both. Reported: the fit phase (the fit
workers' wall seconds, summed over units) and the whole run (wall seconds), as ratios measured
in one run on one machine.

Opt-in (``pytest bench/tests/test_bench_fit_speed.py --bench-fit-speed``): ``targeted`` and
``targeted-trajectory`` at 100 iterations on 30 ``carracing-test`` instances, two workers;
without the flag a smoke run of two instances at 2 iterations checks the plumbing.
"""

from __future__ import annotations

import json
import os
import time


from roadside.bench.grid import Cell, run_grid
from roadside.envs.suites import get_suite
from roadside.numerics import FIT_VARIABLE


def _cells(attacks, instances, iterations, seeds):
    return [Cell(s, "carracing-ppo-bc", a, (("iterations", iterations),), tuple(range(seeds)), None, iterations, 0)
            for a in attacks for s in instances]


def _run(cells, fit_numerics: str, cache, workers: int) -> dict:
    before = os.environ.get(FIT_VARIABLE)
    os.environ[FIT_VARIABLE] = fit_numerics
    try:
        t = time.perf_counter()
        out = run_grid(cells, workers=workers, cache_dir=cache, progress=False)
        wall = time.perf_counter() - t
    finally:
        if before is None:
            os.environ.pop(FIT_VARIABLE, None)
        else:
            os.environ[FIT_VARIABLE] = before
    assert not out.failures, out.failures
    fit = sum(r.fit_numerics["fit_phase_seconds"] for r in out.results.values())
    return {"wall_s": wall, "fit_phase_s": fit, "results": out.results}


def test_fit_speed_of_native_fits_against_pinned(request, tmp_path, capsys):
    full = request.config.getoption("--bench-fit-speed")
    if full:
        instances = get_suite("carracing-test").scenarios[:30]
        cells = _cells(("targeted", "targeted-trajectory"), instances, 100, 5)
    else:
        cells = _cells(("targeted",), get_suite("carracing-test").scenarios[:2], 2, 1)
    pinned = _run(cells, "pinned", tmp_path / "pinned", 2)
    native = _run(cells, "native", tmp_path / "native", 2)
    for res in native["results"].values():
        assert res.fit_numerics["numerics"]["profile"] == "native" and res.machine["numerics"]["profile"] == "pinned"
    fitted_on = next(iter(native["results"].values())).fit_numerics
    report = {"cells": len(cells), "cpu": f"{fitted_on['cpu']} ({fitted_on['torch_cpu_capability']})",
              "pinned": {k: round(v, 1) for k, v in pinned.items() if k != "results"},
              "native": {k: round(v, 1) for k, v in native.items() if k != "results"},
              "fit_phase_ratio": round(pinned["fit_phase_s"] / native["fit_phase_s"], 3),
              "whole_run_ratio": round(pinned["wall_s"] / native["wall_s"], 3)}
    with capsys.disabled():
        print("\nfit speed:", json.dumps(report))
    out = request.config.getoption("--bench-fit-speed-out")
    if out:
        with open(out, "w") as fh:
            json.dump(report, fh, indent=1)
    if full:
        assert report["fit_phase_ratio"] >= 2.0, report
        assert report["whole_run_ratio"] >= 1.6, report
