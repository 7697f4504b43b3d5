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


def place_reference_car(env, x: float, y: float, angle: float) -> None:
    """Put gymnasium's car at rest at a pose (gymnasium has no start_pose option)."""
    from gymnasium.envs.box2d.car_dynamics import SIZE, WHEELPOS, Car

    env.car.destroy()
    env.car = Car(env.world, angle, x, y)
    c, s = math.cos(angle), math.sin(angle)
    for w, (wx, wy) in zip(env.car.wheels, WHEELPOS):  # on their joints, as start_pose puts them
        wx, wy = wx * SIZE, wy * SIZE
        w.position = (x + c * wx - s * wy, y + s * wx + c * wy)


def poses_along_track(track, rng: np.random.Generator, count: int) -> list[tuple[float, float, float]]:
    """Poses on and beside the road: a tile point, a lateral offset, a heading perturbation."""
    poses = []
    for _ in range(count):
        i = int(rng.integers(len(track)))
        _, beta, x, y = track[i]
        off = rng.uniform(-9.0, 9.0)
        poses.append((x + off * math.cos(beta), y + off * math.sin(beta), beta + rng.uniform(-0.6, 0.6)))
    return poses


def frame_at_pose(ref, ours, seed: int, pose, t: float = 1.5):
    """Both envs' state pixels with the car at rest at ``pose`` at time ``t``."""
    ours.reset(seed=seed, options={"start_pose": pose})
    ours.t = t
    ours.reward = 0.0
    ours_frame = ours._render_state()
    ref.reset(seed=seed)
    place_reference_car(ref, *pose)
    ref.step(None)  # as our reset does: one physics step at rest, contacts and tile colours
    ref.t = t
    ref.reward = 0.0
    ref_frame = ref._render("state_pixels")
    return ref_frame, ours_frame
