"""Train the CarRacing pixel victim: behaviour cloning from the privileged expert, then DAgger.

Thesis §4.1: an SB3 PPO ``ActorCriticCnnPolicy`` on 4 stacked grayscale 96 × 96 frames with
actions (steer, gas, brake), distilled from :class:`~roadside.baselines.expert.CarRacingExpert`
(which reads the simulator state, never the pixels) by the loop of
:mod:`roadside.baselines.dagger`. Each training seed is one track, driven from the env's own
start. Training tracks are seeds ``train_seed_offset + 0, 1, ...``; the zoo's test seeds are
100000-100099 and never used here.

Usage::

    python -m roadside.baselines.train_victim --out runs/victim/carracing-ppo-bc.pt
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import gymnasium as gym

from roadside.baselines import dagger
from roadside.baselines.expert import CarRacingExpert
from roadside.cli_args import parse_dataclass


@dataclass(frozen=True)
class Args(dagger.DaggerArgs):
    """The CarRacing victim's arguments: ``DaggerArgs`` with its defaults as they are."""

def make_course(args: Args) -> dagger.Course:
    """One env; a seed is one track, driven from the env's own start."""
    return dagger.Course(envs=(gym.make(args.env_id),), expert=CarRacingExpert())


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    return dagger.run(args, make_course, "roadside.baselines.train_victim", argv)


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.baselines.train_victim")
    sys.exit(main())
