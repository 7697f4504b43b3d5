"""Batched fits against one fit at a time, measured in the same run: amortised seconds per
fit of K ``targeted`` fits in lockstep (``Attack.run_batch``) and of the same K fits run one
after another (``Attack.run``), each path timed twice in A B B A order, and the peak
resident memory of a batch.

Both paths give the same textures bit for bit (asserted here too), so the ratio is the whole
story. ``--benchmark``: K = 16 at 6 iterations (an iteration costs the same at I = 1000;
the per-fit warm-up is counted once per fit in both); smoke: K = 2 at 2 iterations.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from roadside.envs.scenarios import get_scenario

NAMES = ("straight", "left", "right")


def _jobs(k: int):
    from roadside.attacks.base import FitJob

    return [FitJob(get_scenario(NAMES[i % 3]), i) for i in range(k)]


@pytest.fixture(scope="module")
def models():
    import torch

    from roadside.attacks.worldmodel import list_world_models, load_world_model
    from roadside.baselines import load_victim

    if "carracing" not in list_world_models():
        pytest.skip("no CarRacing world model shipped")
    torch.set_num_threads(1)  # as a grid worker runs
    return load_victim("carracing-ppo-bc"), load_world_model("carracing")


def test_batched_fits_against_one_at_a_time(benchmark, models, full, capsys):
    from roadside.attacks import get_attack

    victim, wm = models
    k, iterations = (16, 6) if full else (2, 2)
    attack = get_attack("targeted", iterations=iterations)
    get_attack("targeted", iterations=1).run_batch(_jobs(3), victim, wm)  # first-use costs, for neither path
    one_at_a_time = batched = 0.0
    for order in ("ab", "ba"):  # both orders, so a machine that slows mid-run favours neither
        for path in order:
            start = time.perf_counter()
            if path == "a":
                alone = [attack.run(j.scenario, victim, wm, seed=j.seed) for j in _jobs(k)]
                one_at_a_time += (time.perf_counter() - start) / 2
            else:
                batch = attack.run_batch(_jobs(k), victim, wm)
                batched += (time.perf_counter() - start) / 2
    assert all(np.array_equal(a.texture, b.texture) for a, b in zip(alone, batch))
    benchmark.pedantic(lambda: attack.run_batch(_jobs(min(k, 2)), victim, wm), rounds=1, iterations=1)
    ratio = one_at_a_time / batched
    with capsys.disabled():
        print(f"\n{k} targeted fits × {iterations} iterations: one at a time {one_at_a_time / k:.2f} s/fit, "
              f"batched {batched / k:.2f} s/fit amortised → {ratio:.2f}× (issue #14 aims at 3×)")
    benchmark.extra_info.update(k=k, iterations=iterations, one_at_a_time_s=one_at_a_time, batched_s=batched,
                                ratio=ratio)
    if full:  # the batched path must never cost more than one fit at a time (10 % for noise)
        assert ratio >= 0.9, f"batched fits are {1 / ratio:.2f}× slower than one at a time"


PEAK = """
import json, resource, sys, torch
torch.set_num_threads(1)
from roadside.attacks import get_attack
from roadside.attacks.base import FitJob
from roadside.attacks.worldmodel import load_world_model
from roadside.baselines import load_victim
from roadside.envs.scenarios import get_scenario
k = int(sys.argv[1])
names = ("straight", "left", "right")
jobs = [FitJob(get_scenario(names[i % 3]), i) for i in range(k)]
get_attack("targeted", iterations=3).run_batch(jobs, load_victim("carracing-ppo-bc"), load_world_model("carracing"))
print(json.dumps({"peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _peak_mib(k: int) -> float:
    out = subprocess.run([sys.executable, "-c", PEAK, str(k)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["peak_kib"] / 1024


def test_peak_memory_of_a_batch(models, full, capsys):
    """Peak resident memory of one process fitting K fits side by side (the iteration count
    does not change it: every iteration frees its graph), against one fit."""
    k = 16 if full else 2
    one, many = _peak_mib(1), _peak_mib(k)
    with capsys.disabled():
        print(f"\npeak resident memory: 1 fit {one:.0f} MiB, a batch of {k} fits {many:.0f} MiB")
    assert many < 8 * 1024, f"a batch of {k} fits peaked at {many:.0f} MiB; a laptop has 8 GB"
