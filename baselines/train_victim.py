"""Train the CarRacing pixel victim: behaviour cloning from the privileged expert, then DAgger.

Thesis §4.1: an actor-critic on 4 stacked grayscale 96 × 96 frames with continuous
actions (steer, gas, brake). Instead of PPO from scratch (days of CPU), the policy — a
stable-baselines3 PPO ``ActorCriticCnnPolicy`` with NatureCNN features — is distilled
from :class:`~roadside.baselines.expert.CarRacingExpert`, which reads the simulator
state and never the pixels:

1. the expert drives ``expert_episodes`` tracks; every frame is labelled with its action;
2. the policy's Gaussian mean is regressed on the labels (MSE); the value head is
   regressed on the discounted returns (γ = 0.99) so that the critic means something;
3. DAgger: the student drives (each step, with probability β, the expert's action is
   executed instead), the expert labels every visited state, the data are aggregated and
   the policy is trained further — so the student learns to recover from its own mistakes;
4. ``log_std`` is set to ``final_log_std``; the deterministic action is the mean anyway.

Frames are stored as uint8 grayscale ``(96, 96)`` per step and stacked on the fly (the
same oldest-first stacking as :class:`~roadside.baselines.observation.FrameStacker`).
Training tracks are seeds ``train_seed_offset + 0, 1, ...``; the zoo's test seeds are
100000-100099 and never used here.

Usage::

    python -m roadside.baselines.train_victim --out runs/victim/carracing-ppo-bc.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import roadside  # noqa: F401  (registers roadside/CarRacing-v0)
from roadside.baselines.expert import CarRacingExpert
from roadside.baselines.observation import STACK, grayscale
from roadside.baselines.victim import ACTION_HIGH, ACTION_LOW, make_policy

log = logging.getLogger("train_victim")


@dataclass(frozen=True)
class Args:
    env_id: str = "roadside/CarRacing-v0"
    """gymnasium id of the env to drive"""
    seed: int = 1
    """seed of torch (weight init) and numpy (β coin flips, minibatch order)"""
    train_seed_offset: int = 0
    """training track seeds are train_seed_offset + 0, 1, 2, ... (the test seeds are 100000+)"""
    expert_episodes: int = 30
    """episodes driven by the expert alone for the initial behaviour-cloning data"""
    dagger_iterations: int = 4
    """DAgger rounds after behaviour cloning (student drives, expert labels, retrain)"""
    dagger_episodes: int = 15
    """episodes driven per DAgger round"""
    beta0: float = 0.5
    """chance of executing the expert's action in DAgger round 1; falls linearly to 0 by the last"""
    bc_epochs: int = 4
    """passes over the expert data in the behaviour-cloning phase"""
    dagger_epochs: int = 3
    """passes over the aggregated data after each DAgger round"""
    lr: float = 3e-4
    """Adam learning rate (decayed linearly to lr_final_frac * lr over the last round)"""
    lr_final_frac: float = 0.1
    """final learning rate as a fraction of lr"""
    batch_size: int = 128
    """minibatch size"""
    gamma: float = 0.99
    """discount of the value targets"""
    value_scale: float = 100.0
    """returns are divided by this in the value MSE (the critic must not dominate the shared CNN)"""
    value_coef: float = 0.5
    """weight of the value loss"""
    final_log_std: float = -2.0
    """log standard deviation of the Gaussian policy written into the saved weights"""
    max_steps: int = 1000
    """steps per episode at most (the env's own time limit)"""
    val_episodes: int = 5
    """student-only validation episodes at the end (seeds 50000+; not the test seeds)"""
    threads: int = 2
    """torch CPU threads"""
    out: str = "runs/victim/carracing-ppo-bc.pt"
    """where to write the policy state dict (a JSON with the run's record goes beside it)"""


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for f in dataclasses.fields(Args):
        flag = f"--{f.name.replace('_', '-')}"
        parser.add_argument(flag, type=type(f.default), default=f.default)
    return Args(**vars(parser.parse_args(argv)))


def setup_logging(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S")
    for handler in (logging.StreamHandler(sys.stdout), logging.FileHandler(path, mode="w")):
        handler.setFormatter(fmt)
        log.addHandler(handler)
    log.setLevel(logging.INFO)


# --------------------------------------------------------------------------- data
@dataclass
class Episode:
    frames: np.ndarray  # uint8 (T, 96, 96): the grayscale frame observed at each step
    actions: np.ndarray  # float32 (T, 3): the expert's label at each step
    returns: np.ndarray  # float32 (T,): discounted return from each step on
    total: float  # undiscounted episode return


def to_uint8(frame: np.ndarray) -> np.ndarray:
    return np.round(grayscale(frame) * 255.0).astype(np.uint8)


def discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    out = np.zeros(len(rewards), dtype=np.float32)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


@torch.no_grad()
def student_action(policy, frames: list[np.ndarray]) -> np.ndarray:
    idx = [max(len(frames) - STACK + k, 0) for k in range(STACK)]
    x = torch.from_numpy(np.stack([frames[i] for i in idx])[None].astype(np.float32) / 255.0)
    mean = policy._predict(x, deterministic=True).numpy()[0]
    return np.clip(mean, ACTION_LOW, ACTION_HIGH)


def rollout(env: gym.Env, expert: CarRacingExpert, policy, seed: int, beta: float,
            rng: np.random.Generator, args: Args) -> Episode:
    """One episode; the executed action is the expert's with probability β, else the student's.

    ``policy=None`` means the expert drives throughout. Every state is labelled by the expert.
    """
    obs, _ = env.reset(seed=seed)
    expert.reset()
    frames, labels, rewards = [], [], []
    for _ in range(args.max_steps):
        frames.append(to_uint8(obs))
        label = expert.act(env)
        labels.append(label)
        use_expert = policy is None or rng.random() < beta
        action = label if use_expert else student_action(policy, frames)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            break
    rewards = np.asarray(rewards, dtype=np.float32)
    return Episode(np.stack(frames), np.stack(labels).astype(np.float32),
                   discounted(rewards, args.gamma), float(rewards.sum()))


class Dataset:
    """Aggregated episodes; stacks ``(B, 4, 96, 96)`` are built from the uint8 frames on demand."""

    def __init__(self) -> None:
        self.episodes: list[Episode] = []

    def add(self, ep: Episode) -> None:
        self.episodes.append(ep)

    def freeze(self) -> None:
        self.frames = np.concatenate([e.frames for e in self.episodes])
        self.actions = torch.from_numpy(np.concatenate([e.actions for e in self.episodes]))
        self.returns = torch.from_numpy(np.concatenate([e.returns for e in self.episodes]))
        starts = np.cumsum([0] + [len(e.frames) for e in self.episodes[:-1]])
        self.start = np.concatenate(
            [np.full(len(e.frames), s) for e, s in zip(self.episodes, starts)]
        )
        self.t = np.concatenate([np.arange(len(e.frames)) for e in self.episodes])

    def __len__(self) -> int:
        return len(self.frames)

    def batch(self, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        offsets = np.arange(STACK) - (STACK - 1)  # oldest first; the first frame repeats
        rows = self.start[idx, None] + np.maximum(self.t[idx, None] + offsets, 0)
        x = torch.from_numpy(self.frames[rows]).float().div_(255.0)
        return x, self.actions[idx], self.returns[idx]


# --------------------------------------------------------------------------- training
def train(policy, optimizer, data: Dataset, epochs: int, lr_from: float, lr_to: float,
          rng: np.random.Generator, args: Args) -> dict[str, float]:
    data.freeze()
    n_batches = epochs * (len(data) // args.batch_size)
    sums = {"action_mse": 0.0, "value_mse": 0.0}
    policy.train()
    for step in range(n_batches):
        if step % (len(data) // args.batch_size) == 0:
            order = rng.permutation(len(data))
        k = step % (len(data) // args.batch_size)
        idx = order[k * args.batch_size:(k + 1) * args.batch_size]
        for group in optimizer.param_groups:
            group["lr"] = lr_from + (lr_to - lr_from) * step / max(n_batches - 1, 1)
        x, a, g = data.batch(idx)
        features = policy.extract_features(x, policy.pi_features_extractor)
        latent_pi, latent_vf = policy.mlp_extractor(features)
        action_mse = torch.mean((policy.action_net(latent_pi) - a) ** 2)
        value = policy.value_net(latent_vf).squeeze(-1)
        value_mse = torch.mean(((value - g) / args.value_scale) ** 2)
        loss = action_mse + args.value_coef * value_mse
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        sums["action_mse"] += action_mse.item()
        sums["value_mse"] += value_mse.item()
        if (step + 1) % 200 == 0:
            log.info("  step %d/%d action_mse %.4f value_mse %.4f", step + 1, n_batches,
                     sums["action_mse"] / (step + 1), sums["value_mse"] / (step + 1))
    policy.eval()
    return {k: v / max(n_batches, 1) for k, v in sums.items()}


def save(policy, path: Path, args: Args) -> None:
    """Write the policy's state dict with ``log_std = final_log_std`` (atomically)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    log_std = policy.log_std.detach().clone()
    with torch.no_grad():
        policy.log_std.fill_(args.final_log_std)
    tmp = path.with_suffix(".tmp")
    # The shared NatureCNN appears under three prefixes; saving the state dict as is keeps
    # one copy of each storage (cloning would triple the file).
    torch.save(policy.state_dict(), tmp)
    os.replace(tmp, path)
    with torch.no_grad():
        policy.log_std.copy_(log_std)


def write_record(path: Path, record: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2))
    os.replace(tmp, path.with_suffix(".json"))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    setup_logging(out.with_suffix(".log"))
    argv_used = argv if argv is not None else sys.argv[1:]
    command = "python -m roadside.baselines.train_victim " + shlex.join(argv_used)
    log.info("command: %s", command)
    log.info("args: %s", json.dumps(dataclasses.asdict(args)))
    t0 = time.time()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    env = gym.make(args.env_id)
    expert = CarRacingExpert()
    policy = make_policy()
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.lr)
    data = Dataset()
    next_seed = args.train_seed_offset
    history = []

    log.info("behaviour cloning: %d expert episodes", args.expert_episodes)
    for _ in range(args.expert_episodes):
        data.add(rollout(env, expert, None, next_seed, 1.0, rng, args))
        next_seed += 1
    expert_mean = float(np.mean([e.total for e in data.episodes]))
    log.info("expert return %.1f over %d frames (%.0f s)", expert_mean,
             sum(len(e.frames) for e in data.episodes), time.time() - t0)
    last = args.dagger_iterations == 0
    lr_end = args.lr * (args.lr_final_frac if last else 1.0)
    stats = train(policy, optimizer, data, args.bc_epochs, args.lr, lr_end, rng, args)
    history.append({"round": 0, "beta": 1.0, "return": expert_mean, "frames": len(data), **stats,
                    "elapsed_s": time.time() - t0})
    log.info("round 0 done: %s", history[-1])

    def checkpoint(r: int) -> None:
        """After every round: ``<out>.round<r>.pt`` and its record, in case the run is cut short."""
        path = out.with_name(f"{out.stem}.round{r}.pt")
        save(policy, path, args)
        write_record(path, {"command": command, "args": dataclasses.asdict(args),
                            "wall_time_s": round(time.time() - t0, 1), "stopped_after_round": r,
                            "train_track_seeds": [args.train_seed_offset, next_seed - 1],
                            "history": history})

    checkpoint(0)

    for r in range(1, args.dagger_iterations + 1):
        beta = args.beta0 * (1 - (r - 1) / max(args.dagger_iterations - 1, 1))
        totals = []
        for _ in range(args.dagger_episodes):
            ep = rollout(env, expert, policy, next_seed, beta, rng, args)
            data.add(ep)
            totals.append(ep.total)
            next_seed += 1
        log.info("round %d (beta %.2f): driven return %.1f ± %.1f (min %.1f)",
                 r, beta, np.mean(totals), np.std(totals), np.min(totals))
        last = r == args.dagger_iterations
        lr_end = args.lr * (args.lr_final_frac if last else 1.0)
        stats = train(policy, optimizer, data, args.dagger_epochs, args.lr, lr_end, rng, args)
        history.append({"round": r, "beta": beta, "return": float(np.mean(totals)),
                        "frames": len(data), **stats, "elapsed_s": time.time() - t0})
        log.info("round %d done: %s", r, history[-1])
        checkpoint(r)

    with torch.no_grad():
        policy.log_std.fill_(args.final_log_std)

    val = []
    for i in range(args.val_episodes):
        val.append(rollout(env, expert, policy, 50000 + i, 0.0, rng, args).total)
    if val:
        log.info("validation (seeds 50000-%d, student only): %.1f ± %.1f",
                 50000 + args.val_episodes - 1, np.mean(val), np.std(val))

    save(policy, out, args)
    wall = time.time() - t0
    record = {"command": command, "args": dataclasses.asdict(args), "wall_time_s": round(wall, 1),
              "train_track_seeds": [args.train_seed_offset, next_seed - 1],
              "history": history, "validation_returns": val}
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2))
    os.replace(tmp, out.with_suffix(".json"))
    log.info("wrote %s (%.1f MB) in %.0f s", out, out.stat().st_size / 1e6, wall)
    return 0


if __name__ == "__main__":
    sys.exit(main())
