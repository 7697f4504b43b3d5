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


def test_inference_frames_per_second(victim_and_batch, full, capsys):
    victim, x = victim_and_batch
    repeats, calls = (7, 20) if full else (1, 2)

    def run():
        with torch.no_grad():
            for _ in range(calls):
                victim(x)

    run()  # warm-up
    fps = calls * BATCH / best_time(run, repeats)
    with capsys.disabled():
        print(f"\nvictim {NAME}: {fps:.0f} frames/s at batch {BATCH}, "
              f"{torch.get_num_threads()} threads "
              f"(target {TARGET_FPS:.0f}{'' if full else ', smoke run: not asserted'})")
    if full:
        assert fps >= TARGET_FPS
