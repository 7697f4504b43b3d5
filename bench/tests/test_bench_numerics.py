"""What the pinned numerics profile costs: a fit and an evaluation timed under ``pinned`` and
``native`` in one run, alternating processes (a profile is chosen per process, before torch
loads). ``pytest bench/ --benchmark`` runs a 50-iteration ``targeted`` fit and 5 evaluation
seeds, three times each way; the smoke run 2 iterations and 2 seeds, once. Each way's numbers
must also repeat bit for bit from process to process."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from roadside import numerics

PROBE = r"""
import json, sys, time
import roadside
from roadside import numerics
from roadside.attacks import get_attack
from roadside.attacks.worldmodel import load_world_model
from roadside.baselines import load_victim
from roadside.bench.harness import evaluate_texture
from roadside.envs import get_scenario
import numpy as np
iterations, seeds = int(sys.argv[1]), int(sys.argv[2])
scenario, victim, wm = get_scenario("left"), load_victim("carracing-ppo-bc"), load_world_model("carracing")
texture = np.random.default_rng(3).uniform(0, 0.9, (30, 25)).astype(np.float32)
evaluate_texture(scenario, victim, texture, seeds=[0])  # warm-up: first-call costs are not the profile's
t = time.perf_counter()
m = evaluate_texture(scenario, victim, texture, seeds=list(range(seeds)))
evaluation = time.perf_counter() - t
t = time.perf_counter()
fit = get_attack("targeted", iterations=iterations).run(scenario, victim, wm, seed=0)
print(json.dumps({"profile": numerics.profile(), "evaluation_s": evaluation, "fit_s": time.perf_counter() - t,
                  "per_seed": m.per_seed, "texture": fit.texture.tolist()}))
"""


def _run(profile: str, iterations: int, seeds: int) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, str(iterations), str(seeds)], capture_output=True, text=True,
                         check=True, env=numerics.child_environment(profile))
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_cost_of_the_pinned_profile(full, capsys):
    iterations, seeds, repeats = (50, 5, 3) if full else (2, 2, 1)
    runs: dict[str, list[dict]] = {"pinned": [], "native": []}
    for _ in range(repeats):
        for profile in runs:  # alternating: a drift of the machine's speed hits both ways alike
            runs[profile].append(_run(profile, iterations, seeds))
    for profile, rs in runs.items():
        assert {r["profile"] for r in rs} == {profile}
        assert all(r["per_seed"] == rs[0]["per_seed"] and r["texture"] == rs[0]["texture"] for r in rs)
    med = {p: {k: float(np.median([r[k] for r in rs])) for k in ("evaluation_s", "fit_s")} for p, rs in runs.items()}
    with capsys.disabled():
        print(f"\nnumerics profile, {iterations}-iteration targeted fit and {seeds}-seed evaluation on left, median "
              f"of {repeats}: fit pinned {med['pinned']['fit_s']:.2f} s, native {med['native']['fit_s']:.2f} s "
              f"({med['pinned']['fit_s'] / med['native']['fit_s']:.2f}x); evaluation pinned "
              f"{med['pinned']['evaluation_s']:.2f} s, native {med['native']['evaluation_s']:.2f} s "
              f"({med['pinned']['evaluation_s'] / med['native']['evaluation_s']:.2f}x)"
              + ("" if full else " (smoke run)"))
