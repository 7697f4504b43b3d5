"""Train a defended victim: BC + DAgger on roads dressed with textured objects, refitted as it learns.

The loop, policy and observation of the family's own victims (its ``training_course``:
:mod:`roadside.baselines.train_victim` for CarRacing, :mod:`roadside.baselines.train_highway_victim`
for the highway), with the adversarial training of
:mod:`roadside.bench.defence`: each episode ``n_objects`` objects of the threat model's
size lie beside the road with noise textures, the textures the leaderboard's entries fitted
against ``pool_victim``, and — after every DAgger round — textures that ``refit_attacks``
fit against the current student on ``refit_scenarios`` instances (``refit_iterations``
each). The expert labels every state from the simulator, so the student learns to ignore
the objects.

Usage::

    python -m roadside.bench.train_defended_victim --family carracing --out runs/defended/carracing-defended.pt
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

import numpy as np

from roadside.attacks import get_attack
from roadside.baselines import dagger
from roadside.bench.defence import Dresser, TexturePool, object_shape
from roadside.cli_args import parse_dataclass, reject
from roadside.envs.families import CARRACING
from roadside.envs.family import get_family, list_families
from roadside.envs.scenarios import list_scenarios
from roadside.envs.suites import list_suites


def defended_families() -> list[str]:
    """The families a defended victim can train on: those with a training course (the
    undefended course it starts from) and road frames (where the objects lie)."""
    return [name for name in list_families()
            if get_family(name).training_course is not None and get_family(name).road_frames is not None]


@dataclass(frozen=True)
class Args(dagger.DaggerArgs):
    """``DaggerArgs`` (their defaults: the CarRacing victim's) and the defence's settings."""

    family: str = CARRACING.name
    """the env family, one with a training course and road frames (env_id "" = the family's)"""
    env_id: str = ""
    seed: int = 3
    train_seed_offset: int = 3000
    out: str = "runs/defended/carracing-defended.pt"
    target_speed: float = 18.0
    """highway only: the expert's cruise speed [m/s]"""
    expert_headway: float = 0.0
    """highway-traffic only: the expert's time headway to the vehicle ahead [s] (0: its default)"""
    expert_jam_gap: float = 0.0
    """highway-traffic only: the expert's bumper-to-bumper gap at rest [m] (0: its default)"""
    n_objects: int = 6
    """objects beside the road per dressed episode"""
    clean_share: float = 0.2
    """share of episodes driven without objects"""
    pool_victim: str = ""
    """the victim whose leaderboard textures seed the pool ("" = the family's default victim)"""
    refit_attacks: tuple[str, ...] = ("untargeted",)
    """attacks refitted against the student after every round"""
    refit_scenarios: int = 4
    """scenario instances each refit attack fits per round"""
    refit_iterations: int = 20
    """iterations of each refit"""


def check_args(args: Args) -> None:
    """Refuse impossible settings before anything is built (``ValueError`` naming the value)."""
    families = defended_families()
    if args.family not in families:
        raise ValueError(f"--family {args.family!r} is not accepted; expected one of {', '.join(families)}")
    dagger.check_args(args)  # the loop's own settings
    reject(args, ("refit_iterations",), lambda v: v >= 1, ">= 1")
    reject(args, ("n_objects", "refit_scenarios"), lambda v: v >= 0, ">= 0")
    reject(args, ("clean_share",), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
    for name in args.refit_attacks:
        get_attack(name)  # KeyError listing the registered attacks


def make_course(args: Args) -> dagger.Course:
    spec = get_family(args.family)
    pool_victim = args.pool_victim or spec.default_victim
    pool = TexturePool(shape=object_shape(args.family))
    dagger.log.info("texture pool: %d textures fitted against %s by the leaderboard's entries",
                    pool.load_entries(pool_victim), pool_victim)
    scenarios = _refit_scenarios(args.family)

    def after_round(policy, r: int) -> None:
        rng = np.random.default_rng([args.seed, r])
        for k, attack in enumerate(args.refit_attacks):
            picks = rng.choice(len(scenarios), min(args.refit_scenarios, len(scenarios)), replace=False)
            chosen = [scenarios[i] for i in picks]
            added = pool.refit(policy, chosen, attack, args.refit_iterations, seed=1000 * r + 100 * k)
            dagger.log.info("round %d: %s refitted on %s: %d textures (pool %d)", r, attack,
                            ", ".join(chosen), added, len(pool.fitted))

    course = spec.make_course(args)
    return dataclasses.replace(course, dress=Dresser(args.family, pool, args.n_objects, args.clean_share),
                               after_round=after_round if args.refit_scenarios else None,
                               provenance={**course.provenance, "texture_pool": {
                                   "victim": pool_victim, "leaderboard_textures": dict(pool.sources)}})


def _refit_scenarios(family: str) -> list[str]:
    """The family's dev suite if it has one (free for tuning), else its hand-placed scenarios."""
    dev = f"{family}-dev"
    return list_scenarios(family=family, suite=dev) if dev in list_suites() else list_scenarios(family=family)


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    check_args(args)
    if not args.env_id:
        args = dataclasses.replace(args, env_id=get_family(args.family).env_id)
    return dagger.run(args, make_course, "roadside.bench.train_defended_victim", argv)


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.bench.train_defended_victim")
    sys.exit(main())
