"""The victims' interface to an env: what they see (grayscale, 4 stacked frames in [0, 1])
and what they may do (the action bounds).

One definition used everywhere — training, evaluation, attacks, the world model, the
torch composite — so a victim always sees exactly what it was trained on; it lives in
``envs``, the lowest layer that needs it. numpy at the env, torch beyond it;
``stack_to_tensor`` is the one conversion between the two.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np

from roadside.exact import matmul

STACK = 4
SIZE = 96
GRAY_WEIGHTS = np.array([0.299, 0.587, 0.114], dtype=np.float32)  # ITU-R BT.601 luma
ACTION_LOW = np.array([-1.0, 0.0, 0.0], dtype=np.float32)  # steer, gas, brake
ACTION_HIGH = np.array([1.0, 1.0, 1.0], dtype=np.float32)


def grayscale(frame: np.ndarray) -> np.ndarray:
    """uint8 ``(96, 96, 3)`` RGB (or float in [0, 1]) → float32 ``(96, 96)`` in [0, 1]."""
    arr = np.asarray(frame)
    if arr.shape != (SIZE, SIZE, 3):
        raise ValueError(f"frame shape {arr.shape} is not accepted; expected ({SIZE}, {SIZE}, 3) RGB")
    if arr.dtype == np.uint8:
        arr = arr.astype(np.float32) / 255.0
    elif arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or arr.min() < 0.0 or arr.max() > 1.0:
            raise ValueError("float frames must be finite and in [0, 1]")
        arr = arr.astype(np.float32)
    else:
        raise TypeError(f"frame dtype {arr.dtype} is not accepted; expected uint8 or float in [0, 1]")
    return matmul(arr, GRAY_WEIGHTS)


class FrameStacker:
    """The last four grayscale frames, oldest first; the first frame fills the stack."""

    def __init__(self, stack: int = STACK):
        self.stack = stack
        self.frames: deque[np.ndarray] = deque(maxlen=stack)

    def reset(self, frame: np.ndarray) -> np.ndarray:
        g = grayscale(frame)
        self.frames.clear()
        for _ in range(self.stack):
            self.frames.append(g)
        return self.observation()

    def push(self, frame: np.ndarray) -> np.ndarray:
        self.frames.append(grayscale(frame))
        return self.observation()

    def observation(self) -> np.ndarray:
        return np.stack(self.frames, axis=0)


class VictimObservation(gym.Wrapper):
    """Wraps an env so that observations are the victims' float32 ``(4, 96, 96)`` stacks."""

    def __init__(self, env: gym.Env, stack: int = STACK):
        super().__init__(env)
        self.stacker = FrameStacker(stack)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (stack, SIZE, SIZE), dtype=np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        info["frame"] = obs
        return self.stacker.reset(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["frame"] = obs
        return self.stacker.push(obs), reward, terminated, truncated, info


def check_stack(x) -> None:
    """Reject a victim input that is not a finite float ``(B, 4, 96, 96)`` in [0, 1]."""
    shape = tuple(x.shape)
    if len(shape) != 4 or shape[1:] != (STACK, SIZE, SIZE):
        raise ValueError(f"observation shape {shape} is not accepted; expected (B, {STACK}, {SIZE}, {SIZE})")
    if not x.dtype.is_floating_point if hasattr(x.dtype, "is_floating_point") else x.dtype.kind != "f":
        raise TypeError(f"observation dtype {x.dtype} is not accepted; expected float in [0, 1]")
    lo, hi = float(x.min()), float(x.max())
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0.0 or hi > 1.0:
        raise ValueError(f"observation values span [{lo:.4g}, {hi:.4g}]; expected finite values in [0, 1]")


def stack_to_tensor(stack: np.ndarray):
    """numpy ``(4, 96, 96)`` or ``(B, 4, 96, 96)`` → a float32 torch tensor with a batch axis."""
    import torch  # lazy: the envs run without torch; only the victims' input tensor needs it

    arr = np.asarray(stack, dtype=np.float32)
    if arr.ndim == 3:
        arr = arr[None]
    return torch.from_numpy(np.ascontiguousarray(arr))
