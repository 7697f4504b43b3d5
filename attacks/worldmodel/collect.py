"""Algorithm 1: the world model's data — rollouts of the victim with noisy actions.

Rollouts of ``length`` (80) steps start at the scenarios' window starts and nearby states
(jittered starts, and starts moved a few tiles along the track); the victim's action gets
``N(0, 1)·ρ`` added, with ρ varied across rollouts, so the off-road states an attack drives
the car into are in the data (thesis §3.2.1). Frames are stored as uint8 grayscale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from roadside.baselines.rollout import lockstep
from roadside.envs.observation import ACTION_HIGH, ACTION_LOW, grayscale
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
    return np.clip(np.rint(grayscale(frame) * 255.0), 0, 255).astype(np.uint8)


def collect(scenarios: list[Scenario], policy, rollouts: int, length: int = 80, seed: int = 0,
            progress: bool = True, batch: int = 8) -> Dataset:
    """Roll ``policy`` (a torch module on (B, 4, 96, 96)) out ``rollouts`` times, ``batch``
    rollouts in lockstep so that the policy runs on batches."""
    rng = np.random.default_rng(seed)
    frames = np.zeros((rollouts, length + 1, 96, 96), dtype=np.uint8)
    actions = np.zeros((rollouts, length, 3), dtype=np.float32)
    noise = np.zeros(rollouts, dtype=np.float32)
    jitters = [None if r < len(scenarios) else int(rng.integers(1, 2**31)) for r in range(rollouts)]
    bar = tqdm(total=rollouts, desc="world-model rollouts", disable=not progress)
    for first in range(0, rollouts, batch):
        ids = list(range(first, min(first + batch, rollouts)))
        envs, stackers = [], []
        for r in ids:
            scenario = scenarios[r % len(scenarios)]
            noise[r] = NOISE_LEVELS[(r // len(scenarios)) % len(NOISE_LEVELS)]
            env = scenario.make_env()
            views = scenario.start(env, jitters[r])
            frames[r, 0] = _gray_u8(views[-1].frame)
            envs.append(env)
            stackers.append(scenario.stacker(views))
        last = {r: 0 for r in ids}  # the last step each rollout took (it holds that frame after)

        def perturb(k, t, a):
            return np.clip(a + rng.standard_normal(3).astype(np.float32) * noise[ids[k]], ACTION_LOW, ACTION_HIGH)

        def on_step(k, t, a, frame, reward, info):
            frames[ids[k], t + 1] = _gray_u8(frame)
            actions[ids[k], t] = a
            last[ids[k]] = t + 1

        # The whole group stays in the batch after an env leaves the playfield (as it always
        # did), so the victim's batched pass, and the data, are what they were.
        lockstep(policy, envs, stackers, length, perturb=perturb, on_step=on_step, batch_ended=True,
                 stop_on_truncated=False)
        for r, t in last.items():  # left the playfield: hold the last frame
            frames[r, t + 1:] = frames[r, t]
        bar.update(len(ids))
    bar.close()
    return Dataset(frames, actions, noise)
