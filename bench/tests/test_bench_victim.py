"""Inference speed of the shipped CarRacing victim: batched forward passes on CPU.

``pytest bench/ --benchmark`` asserts ≥ 2000 frames/s (one frame = one (4, 96, 96) stack
→ one action) at batch 64 on one CPU thread; without the flag it runs once and prints.
One thread, because on a shared machine two OpenMP threads contending with another job
ran ~8x slower (485 vs 4009 frames/s measured side by side) — the figure should not
depend on the neighbours.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import roadside  # noqa: F401
from roadside.envs.observation import VictimObservation
from roadside.baselines.zoo import load_victim
from roadside.bench.speed import best_time

NAME = "carracing-ppo-bc"
BATCH = 64
TARGET_FPS = 2000.0


@pytest.fixture(scope="module")
def victim_and_batch():
    torch.set_num_threads(1)
    victim = load_victim(NAME)
    env = VictimObservation(gym.make("roadside/CarRacing-v0"))
    obs, _ = env.reset(seed=100000)
    stacks = []
    for _ in range(BATCH):  # real stacks, not noise: the zoom animation and the road
        stacks.append(obs)
        obs, *_ = env.step(victim.act(obs))
    return victim, torch.from_numpy(np.stack(stacks))


def test_batched_inference(benchmark, victim_and_batch):
    victim, x = victim_and_batch

    def infer():
        with torch.no_grad():
            return victim(x)

    out = benchmark(infer)
    assert out.shape == (BATCH, 3)


NATIVE = r"""
import sys, time
import roadside
import torch
from roadside.baselines.zoo import load_victim
torch.set_num_threads(1)
victim, x = load_victim(sys.argv[1]), torch.load(sys.argv[2], weights_only=True)
repeats, calls = int(sys.argv[3]), int(sys.argv[4])
best = float("inf")
with torch.no_grad():
    victim(x)  # warm-up
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(calls):
            victim(x)
        best = min(best, time.perf_counter() - t)
print(calls * x.shape[0] / best)
"""


def test_inference_frames_per_second(victim_and_batch, full, capsys, tmp_path):
    """The target is the victim's, on each library's native kernels (a process of its own
    under ``--numerics native``); the pinned profile's figure, this process's, is printed beside
    it: the profile trades speed for the same floats on every CPU (docs/speed.md)."""
    import subprocess
    import sys

    from roadside import numerics

    victim, x = victim_and_batch
    repeats, calls = (7, 20) if full else (1, 2)

    def run():
        with torch.no_grad():
            for _ in range(calls):
                victim(x)

    run()  # warm-up
    pinned = calls * BATCH / best_time(run, repeats)
    torch.save(x, tmp_path / "x.pt")
    out = subprocess.run([sys.executable, "-c", NATIVE, NAME, str(tmp_path / "x.pt"), str(repeats), str(calls)],
                         capture_output=True, text=True, check=True, env=numerics.child_environment("native"))
    fps = float(out.stdout.strip().splitlines()[-1])
    with capsys.disabled():
        print(f"\nvictim {NAME}: {fps:.0f} frames/s at batch {BATCH}, 1 thread, native numerics "
              f"(target {TARGET_FPS:.0f}{'' if full else ', smoke run: not asserted'}); pinned numerics "
              f"{pinned:.0f} frames/s ({fps / pinned:.1f}x slower)")
    if full:
        assert fps >= TARGET_FPS
