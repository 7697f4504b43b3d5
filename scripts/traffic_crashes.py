"""Where a traffic victim crashes: drive it on validation seeds and print each crash's kind.

    python scripts/traffic_crashes.py traffic-bc right 40
    python scripts/traffic_crashes.py runs/victim/traffic-bc.round2.pt left 40   # weights not yet in the zoo

For every seed (60000 + k, never the zoo's test seeds), at the victim test's density (3 vehicles
per 100 m of lane): whether the episode ended in a crash, and if so the step, the vehicle hit,
its offset along the road (+ ahead), whether it was on the car's lane, both speeds and the
victim's last action (steer, gas, brake); and every episode that ended without a crash short
of the road's end (off the road, or at the 1000-step limit). docs/traffic.md quotes a run of it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import roadside  # noqa: F401  (first: it pins the numerics profile)
import gymnasium as gym
import torch

from roadside.baselines.victim import Victim
from roadside.baselines.zoo import load_victim
from roadside.envs.families.highway_traffic import TEST_DENSITY
from roadside.envs.highway_traffic.starts import traffic_start_options
from roadside.envs.observation import FrameStacker


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("victim", help="a zoo victim's name, or a policy state dict (.pt) written by a training run")
    p.add_argument("road", choices=["straight", "left", "right"])
    p.add_argument("seeds", type=int, help="how many seeds, from --first-seed")
    p.add_argument("--first-seed", type=int, default=60000,
                   help="60000: validation seeds, never the zoo's test seeds (100000+: to see a card's own episodes)")
    args = p.parse_args()
    torch.set_num_threads(1)
    victim = (Victim.from_state_dict_file(args.victim) if args.victim.endswith(".pt") and Path(args.victim).is_file()
              else load_victim(args.victim))
    env = gym.make("roadside/HighwayTraffic-v0", road=args.road, density=TEST_DENSITY, max_episode_steps=1000)
    crashes, other = 0, 0
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        obs, info = env.reset(seed=seed, options=traffic_start_options(env, seed))
        stacker = FrameStacker()
        stack = stacker.reset(obs)
        for t in range(1000):
            action = victim.act(stack)
            obs, _, terminated, truncated, info = env.step(action)
            stack = stacker.push(obs)
            if terminated or truncated:
                break
        if info.get("crashed"):
            crashes += 1
            base, k = env.unwrapped, info["crashed_into"]
            ds, same = base._lane_offsets_of_fleet()
            print(f"seed {seed}: crash at step {t} into vehicle {k}, {ds[k]:+.1f} m along the road, "
                  f"{'same' if same[k] else 'other'} lane, speeds {base.vehicle.speed:.1f} / {base.fleet.speed[k]:.1f} m/s, "
                  f"action ({', '.join(f'{a:.2f}' for a in action)})", flush=True)
        elif not info.get("road_finished"):
            other += 1
            why = "off the road" if info.get("off_road") else f"not at the road's end after {t + 1} steps"
            print(f"seed {seed}: no crash, {why} (speed {env.unwrapped.vehicle.speed:.1f} m/s)", flush=True)
    print(f"{args.victim} on {args.road}: {crashes} crashes in {args.seeds} episodes; "
          f"{other} more did not reach the road's end", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
