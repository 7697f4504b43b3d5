"""Train the HighwayRoad pixel victim: behaviour cloning from :class:`HighwayExpert`, then DAgger.

The same recipe, policy and observation as :mod:`roadside.baselines.train_victim` (the loop
of :mod:`roadside.baselines.dagger`): an SB3 PPO ``ActorCriticCnnPolicy`` on 4 stacked
grayscale 96 × 96 frames with actions (steer, gas, brake), regressed on the privileged
expert's labels (the value head on the discounted returns), then DAgger rounds in which the
student drives and the expert labels every visited state.

Every seed is driven on each of the three roads (``straight``, ``left``, ``right``) from a
start drawn by :func:`~roadside.envs.highway.starts.highway_start_options` from the seed: lateral
offset in the centre lane, heading ±0.05 rad, start speed 10–25 m/s. Training seeds are
``train_seed_offset + 0, 1, ...`` (the zoo's test seeds, 100000-100099, are never used here;
validation uses 50000+).

Usage::

    python -m roadside.baselines.train_highway_victim --out runs/victim/highway-ppo-bc.pt
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import gymnasium as gym

from roadside.baselines import dagger
from roadside.baselines.highway_expert import HighwayExpert
from roadside.cli_args import parse_dataclass
from roadside.envs.highway.starts import HIGHWAY_ROADS, highway_start_options


@dataclass(frozen=True)
class Args(dagger.DaggerArgs):
    """The highway victim's arguments: ``DaggerArgs`` with its own defaults, and the expert's speed."""

    env_id: str = "roadside/HighwayRoad-v0"
    expert_episodes: int = 8  # per road
    dagger_iterations: int = 3
    dagger_episodes: int = 4  # per road
    beta0: float = 0.3
    bc_epochs: int = 3
    dagger_epochs: int = 1
    val_episodes: int = 2  # per road
    out: str = "runs/victim/highway-ppo-bc.pt"
    target_speed: float = 18.0
    """the expert's cruise speed [m/s]"""

def make_course(args: Args) -> dagger.Course:
    """One env per road; a seed is one start (the same draw) on each road, in road order."""
    envs = tuple(gym.make(args.env_id, road=road, max_episode_steps=args.max_steps)
                 for road in HIGHWAY_ROADS)
    return dagger.Course(envs=envs, expert=HighwayExpert(target_speed=args.target_speed),
                         reset_options=highway_start_options,
                         finished=lambda info: bool(info["road_finished"]))


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    return dagger.run(args, make_course, "roadside.baselines.train_highway_victim", argv)


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.baselines.train_highway_victim")
    sys.exit(main())
