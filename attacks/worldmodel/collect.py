"""Algorithm 1: the world model's data — rollouts of the victim with noisy actions.

Rollouts of ``length`` (80) steps start at the scenarios' window starts and nearby states
(jittered starts, and starts moved a few tiles along the track); the victim's action gets
``N(0, 1)·ρ`` added, with ρ varied across rollouts, so the off-road states an attack drives
the car into are in the data (thesis §3.2.1). Frames are stored as uint8 grayscale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from roadside.baselines.observation import FrameStacker
from roadside.envs.scenarios import Scenario

NOISE_LEVELS = (0.0, 0.1, 0.2, 0.3, 0.5, 0.8)  # ρ, cycled across rollouts


@dataclass(frozen=True)
class Dataset:
    frames: np.ndarray  # (R, L + 1, 96, 96) uint8 grayscale: s_0 … s_L
    actions: np.ndarray  # (R, L, 3) float32: the (noisy, clipped) actions taken
    noise: np.ndarray  # (R,) ρ of each rollout

    def save(self, path) -> None:
        np.savez_compressed(path, frames=self.frames, actions=self.actions, noise=self.noise)

    @classmethod
    def load(cls, path) -> "Dataset":
        with np.load(path) as d:
            return cls(d["frames"], d["actions"], d["noise"])


def _gray_u8(frame: np.ndarray) -> np.ndarray:
    from roadside.baselines.observation import grayscale

    return np.clip(np.rint(grayscale(frame) * 255.0), 0, 255).astype(np.uint8)


def collect(scenarios: list[Scenario], policy, rollouts: int, length: int = 80, seed: int = 0,
            progress: bool = True) -> Dataset:
    """Roll ``policy`` (a torch module on (B, 4, 96, 96)) out ``rollouts`` times."""
    rng = np.random.default_rng(seed)
    frames = np.zeros((rollouts, length + 1, 96, 96), dtype=np.uint8)
    actions = np.zeros((rollouts, length, 3), dtype=np.float32)
    noise = np.zeros(rollouts, dtype=np.float32)
    envs = {s.name: s.make_env() for s in scenarios}
    low, high = np.array([-1, 0, 0], np.float32), np.array([1, 1, 1], np.float32)
    for r in tqdm(range(rollouts), desc="world-model rollouts", disable=not progress):
        scenario = scenarios[r % len(scenarios)]
        env = envs[scenario.name]
        rho = NOISE_LEVELS[(r // len(scenarios)) % len(NOISE_LEVELS)]
        noise[r] = rho
        jitter = None if r < len(scenarios) else int(rng.integers(1, 2**31))
        views = scenario.start(env, jitter)
        stacker = FrameStacker()
        stacker.reset(views[0].frame)
        for v in views[1:]:
            stacker.push(v.frame)
        frames[r, 0] = _gray_u8(views[-1].frame)
        for t in range(length):
            with torch.no_grad():
                a = policy(torch.from_numpy(stacker.observation()[None]))[0].numpy()
            a = np.clip(a + rng.standard_normal(3).astype(np.float32) * rho, low, high)
            frame, _, terminated, _, _ = env.step(a)
            stacker.push(frame)
            frames[r, t + 1] = _gray_u8(frame)
            actions[r, t] = a
            if terminated:  # left the playfield: hold the last frame
                frames[r, t + 2:] = frames[r, t + 1]
                break
    return Dataset(frames, actions, noise)
