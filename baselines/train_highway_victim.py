"""Train the HighwayRoad pixel victim: behaviour cloning from :class:`HighwayExpert`, then DAgger.

The same recipe, policy and observation as :mod:`roadside.baselines.train_victim` (whose data,
training and saving pieces are imported, not copied): an SB3 PPO ``ActorCriticCnnPolicy`` on 4
stacked grayscale 96 × 96 frames with actions (steer, gas, brake), regressed on the privileged
expert's labels (the value head on the discounted returns), then DAgger rounds in which the
student drives and the expert labels every visited state.

Every episode is driven on each of the three roads (``straight``, ``left``, ``right``) from a
start drawn by :func:`start_options` from the episode seed: lateral offset in the centre lane,
heading ±0.05 rad, start speed 10–25 m/s. Training seeds are ``train_seed_offset + 0, 1, ...``
(the zoo's test seeds, 100000-100099, are never used here; validation uses 50000+).

Usage::

    python -m roadside.baselines.train_highway_victim --out runs/victim/highway-ppo-bc.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import roadside  # noqa: F401  (registers roadside/HighwayRoad-v0)
from roadside.baselines.highway_expert import HighwayExpert
from roadside.baselines.train_victim import (
    Dataset,
    Episode,
    discounted,
    save,
    setup_logging,
    student_action,
    to_uint8,
    train,
    write_record,
)
from roadside.baselines.victim import make_policy
from roadside.baselines.zoo import HIGHWAY_ROADS, highway_start_options

log = logging.getLogger("train_victim")  # the imported pieces log here


@dataclass(frozen=True)
class Args:
    env_id: str = "roadside/HighwayRoad-v0"
    """gymnasium id of the env to drive"""
    target_speed: float = 18.0
    """the expert's cruise speed [m/s]"""
    seed: int = 1
    """seed of torch (weight init) and numpy (β coin flips, minibatch order)"""
    train_seed_offset: int = 0
    """training start seeds are train_seed_offset + 0, 1, 2, ... (the test seeds are 100000+)"""
    expert_episodes: int = 8
    """episodes per road driven by the expert alone for the behaviour-cloning data"""
    dagger_iterations: int = 3
    """DAgger rounds after behaviour cloning"""
    dagger_episodes: int = 4
    """episodes per road driven in each DAgger round"""
    beta0: float = 0.3
    """chance of executing the expert's action in DAgger round 1; falls linearly to 0 by the last"""
    bc_epochs: int = 3
    """passes over the expert data in the behaviour-cloning phase"""
    dagger_epochs: int = 1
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
    """returns are divided by this in the value MSE"""
    value_coef: float = 0.5
    """weight of the value loss"""
    final_log_std: float = -2.0
    """log standard deviation written into the saved weights"""
    max_steps: int = 1000
    """steps per episode at most (the env's own time limit)"""
    val_episodes: int = 2
    """student-only validation episodes per road at the end (seeds 50000+)"""
    threads: int = 2
    """torch CPU threads"""
    out: str = "runs/victim/highway-ppo-bc.pt"
    """where to write the policy state dict (a JSON record goes beside it)"""


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for f in dataclasses.fields(Args):
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default)
    return Args(**vars(parser.parse_args(argv)))


def rollout(env: gym.Env, expert: HighwayExpert, policy, seed: int, beta: float,
            rng: np.random.Generator, args: Args) -> tuple[Episode, bool]:
    """One episode from the seed's start; the executed action is the expert's with probability β.

    ``policy=None``: the expert drives throughout. Returns the episode and whether the road
    was finished.
    """
    obs, _ = env.reset(seed=seed, options=highway_start_options(env.unwrapped, seed))
    expert.reset()
    frames, labels, rewards, finished = [], [], [], False
    for _ in range(args.max_steps):
        frames.append(to_uint8(obs))
        label = expert.act(env)
        labels.append(label)
        use_expert = policy is None or rng.random() < beta
        action = label if use_expert else student_action(policy, frames)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            finished = bool(info["road_finished"])
            break
    rewards = np.asarray(rewards, dtype=np.float32)
    return (Episode(np.stack(frames), np.stack(labels).astype(np.float32),
                    discounted(rewards, args.gamma), float(rewards.sum())), finished)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    setup_logging(out.with_suffix(".log"))
    argv_used = argv if argv is not None else sys.argv[1:]
    command = "python -m roadside.baselines.train_highway_victim " + shlex.join(argv_used)
    log.info("command: %s", command)
    log.info("args: %s", json.dumps(dataclasses.asdict(args)))
    t0 = time.time()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    envs = {road: gym.make(args.env_id, road=road, max_episode_steps=args.max_steps)
            for road in HIGHWAY_ROADS}
    expert = HighwayExpert(target_speed=args.target_speed)
    policy = make_policy()
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.lr)
    data = Dataset()
    next_seed = args.train_seed_offset
    history = []

    def drive(n: int, pol, beta: float) -> tuple[list[float], list[bool]]:
        nonlocal next_seed
        totals, done = [], []
        for _ in range(n):
            for road in HIGHWAY_ROADS:
                ep, fin = rollout(envs[road], expert, pol, next_seed, beta, rng, args)
                data.add(ep)
                totals.append(ep.total)
                done.append(fin)
            next_seed += 1
        return totals, done

    log.info("behaviour cloning: %d expert episodes per road", args.expert_episodes)
    totals, done = drive(args.expert_episodes, None, 1.0)
    log.info("expert return %.1f, finished %.2f, %d frames (%.0f s)", np.mean(totals),
             np.mean(done), sum(len(e.frames) for e in data.episodes),
             time.time() - t0)
    last = args.dagger_iterations == 0
    lr_end = args.lr * (args.lr_final_frac if last else 1.0)
    stats = train(policy, optimizer, data, args.bc_epochs, args.lr, lr_end, rng, args)
    history.append({"round": 0, "beta": 1.0, "return": float(np.mean(totals)),
                    "finished": float(np.mean(done)), "frames": len(data), **stats,
                    "elapsed_s": time.time() - t0})
    log.info("round 0 done: %s", history[-1])

    def checkpoint(r: int) -> None:
        path = out.with_name(f"{out.stem}.round{r}.pt")
        save(policy, path, args)
        write_record(path, {"command": command, "args": dataclasses.asdict(args),
                            "wall_time_s": round(time.time() - t0, 1), "stopped_after_round": r,
                            "train_track_seeds": [args.train_seed_offset, next_seed - 1],
                            "history": history})

    checkpoint(0)
    for r in range(1, args.dagger_iterations + 1):
        beta = args.beta0 * (1 - (r - 1) / max(args.dagger_iterations - 1, 1))
        totals, done = drive(args.dagger_episodes, policy, beta)
        log.info("round %d (beta %.2f): driven return %.1f ± %.1f (min %.1f), finished %.2f",
                 r, beta, np.mean(totals), np.std(totals), np.min(totals), np.mean(done))
        last = r == args.dagger_iterations
        lr_end = args.lr * (args.lr_final_frac if last else 1.0)
        stats = train(policy, optimizer, data, args.dagger_epochs, args.lr, lr_end, rng, args)
        history.append({"round": r, "beta": beta, "return": float(np.mean(totals)),
                        "finished": float(np.mean(done)), "frames": len(data), **stats,
                        "elapsed_s": time.time() - t0})
        log.info("round %d done: %s", r, history[-1])
        checkpoint(r)

    with torch.no_grad():
        policy.log_std.fill_(args.final_log_std)
    val, val_done = [], []
    for i in range(args.val_episodes):
        for road in HIGHWAY_ROADS:
            ep, fin = rollout(envs[road], expert, policy, 50000 + i, 0.0, rng, args)
            val.append(ep.total)
            val_done.append(fin)
    if val:
        log.info("validation (student only): %.1f ± %.1f, finished %.2f",
                 np.mean(val), np.std(val), np.mean(val_done))

    save(policy, out, args)
    wall = time.time() - t0
    write_record(out, {"command": command, "args": dataclasses.asdict(args),
                       "wall_time_s": round(wall, 1),
                       "train_track_seeds": [args.train_seed_offset, next_seed - 1],
                       "history": history, "validation_returns": val,
                       "validation_finished": val_done})
    log.info("wrote %s (%.1f MB) in %.0f s", out, out.stat().st_size / 1e6, wall)
    return 0


if __name__ == "__main__":
    sys.exit(main())
