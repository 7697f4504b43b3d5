"""Train the HighwayTraffic pixel victim: behaviour cloning from :class:`TrafficExpert`, then DAgger.

The recipe, policy and observation of :mod:`roadside.baselines.train_highway_victim` (the loop
of :mod:`roadside.baselines.dagger`) on roads with IDM traffic: the student must keep its lane
and its distance to the vehicle ahead, which it sees only in the pixels. Every seed is driven
on each road (``straight``, ``left``, ``right``) at each traffic density of ``densities``, from
the start :func:`~roadside.envs.highway_traffic.starts.traffic_start_options` draws from the
seed; the env draws the traffic from the same seed. Training seeds are ``train_seed_offset +
0, 1, ...`` (the zoo's test seeds, 100000-100099, are never used; validation uses 50000+).

Usage::

    python -m roadside.baselines.train_traffic_victim --out runs/victim/traffic-bc.pt
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import gymnasium as gym

from roadside.baselines import dagger
from roadside.baselines.traffic_expert import TrafficExpert
from roadside.cli_args import parse_dataclass
from roadside.envs.highway.starts import HIGHWAY_ROADS
from roadside.envs.highway_traffic.driver import HEADWAY, JAM_GAP
from roadside.envs.highway_traffic.starts import traffic_start_options

DENSITIES = (2.0, 4.0)  # [vehicles / 100 m / lane]: the victims' training and test traffic


@dataclass(frozen=True)
class Args(dagger.DaggerArgs):
    """The traffic victim's arguments: ``DaggerArgs`` with its own defaults, and the expert's speed."""

    env_id: str = "roadside/HighwayTraffic-v0"
    expert_episodes: int = 6  # per road and density
    dagger_iterations: int = 4
    dagger_episodes: int = 3  # per road and density
    beta0: float = 0.3
    bc_epochs: int = 3
    dagger_epochs: int = 1
    val_episodes: int = 1  # per road and density
    max_steps: int = 1000
    out: str = "runs/victim/traffic-bc.pt"
    target_speed: float = 18.0
    """the expert's cruise speed [m/s]"""
    expert_headway: float = HEADWAY
    """the expert's time headway to the vehicle ahead [s] (the warm-up driver's: 1.5)"""
    expert_jam_gap: float = JAM_GAP
    """the expert's bumper-to-bumper gap at rest [m] (the warm-up driver's: 6)"""


def make_course(args: Args) -> dagger.Course:
    """One env per road and density; a seed is one start (the same draw) in each."""
    envs = tuple(gym.make(args.env_id, road=road, density=density, max_episode_steps=args.max_steps)
                 for road in HIGHWAY_ROADS for density in DENSITIES)
    spacing = {k: v for k, v in (("headway", args.expert_headway), ("jam_gap", args.expert_jam_gap)) if v}
    expert = TrafficExpert(target_speed=args.target_speed, **spacing)  # 0: the expert's default
    return dagger.Course(envs=envs, expert=expert,
                         reset_options=traffic_start_options,
                         finished=lambda info: bool(info["road_finished"]) or not (info["crashed"] or info["off_road"]))


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    return dagger.run(args, make_course, "roadside.baselines.train_traffic_victim", argv)


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.baselines.train_traffic_victim")
    sys.exit(main())
