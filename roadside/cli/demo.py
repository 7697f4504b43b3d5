"""``roadside demo``: the privileged expert drives one episode; frames go to an MP4."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="track seed")
    p.add_argument("--steps", type=int, default=1000, help="at most this many steps")
    p.add_argument("--out", type=Path, default=Path("out/demo.mp4"), help="video file to write")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise ValueError(f"--steps {args.steps} is not accepted; expected an integer >= 1")
    import gymnasium as gym
    from tqdm import tqdm

    from roadside.baselines.expert import CarRacingExpert
    from roadside.leaderboard.video import write_mp4

    env = gym.make("roadside/CarRacing-v0", render_mode="rgb_array").unwrapped
    env.reset(seed=args.seed)
    expert = CarRacingExpert()
    frames, total = [], 0.0
    for _ in tqdm(range(args.steps), desc="driving", unit="step"):
        _, reward, terminated, truncated, _ = env.step(expert.act(env))
        total += reward
        frames.append(env.render())
        if terminated or truncated:
            break
    write_mp4(args.out, frames, fps=50)
    print(f"return {total:.1f} over {len(frames)} steps; video: {args.out}")
    return 0
