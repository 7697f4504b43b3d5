"""Side-by-side helpers: run gymnasium's CarRacing-v3 and ours on the same seed and actions."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import roadside  # noqa: F401  (registers the ids)


def make_pair(**kwargs):
    ref = gym.make("CarRacing-v3", **kwargs).unwrapped
    ours = gym.make("roadside/CarRacing-v0", **kwargs).unwrapped
    return ref, ours


def ref_pose(env) -> np.ndarray:
    hull = env.car.hull
    return np.array([hull.position[0], hull.position[1], hull.angle])


def our_pose(env) -> np.ndarray:
    s = env.agent_state()
    return np.array([s.x, s.y, s.angle])


def action_sequences(steps: int = 200) -> dict[str, np.ndarray]:
    """Scripted (steer, gas, brake) sequences from the start line."""
    t = np.arange(steps)
    seqs = {}
    a = np.zeros((steps, 3))
    a[:, 1] = 0.5
    seqs["straight"] = a.copy()
    a = np.zeros((steps, 3))
    a[:, 1] = 0.3
    a[40:, 0] = -0.3
    seqs["gentle_left"] = a.copy()
    a[40:, 0] = +0.3
    seqs["gentle_right"] = a.copy()
    a = np.zeros((steps, 3))
    a[:100, 1] = 0.8
    a[100:, 2] = 0.5
    seqs["braking"] = a.copy()
    a = np.zeros((steps, 3))
    a[:, 1] = 0.6
    a[30:90, 0] = 0.8
    seqs["onto_grass"] = a.copy()
    a = np.zeros((steps, 3))
    a[:, 1] = 0.4
    a[:, 0] = 0.5 * np.sin(t / 15.0)
    seqs["slalom"] = a.copy()
    return seqs


def run_sequence(env, pose_fn, seed: int, actions: np.ndarray):
    env.reset(seed=seed)
    start = pose_fn(env)
    path = [start[:2]]
    rewards = []
    for a in actions:
        _, r, _, _, _ = env.step(a.astype(np.float32))
        rewards.append(r)
        path.append(pose_fn(env)[:2])
    path = np.array(path)
    travelled = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    return pose_fn(env), travelled, np.array(rewards)


def heading_difference(a: float, b: float) -> float:
    d = (a - b + math.pi) % (2 * math.pi) - math.pi
    return abs(math.degrees(d))
