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

import roadside  # noqa: F401  (registers roadside/CarRacing-v0)
from roadside.baselines import dagger
from roadside.baselines.expert import CarRacingExpert
from roadside.cli_args import parse_dataclass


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


def make_course(args: Args) -> dagger.Course:
    """One env; a seed is one track, driven from the env's own start."""
    return dagger.Course(envs=(gym.make(args.env_id),), expert=CarRacingExpert())


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    return dagger.run(args, make_course, "roadside.baselines.train_victim", argv)


if __name__ == "__main__":
    sys.exit(main())
