"""Write the mined suites: every registered family's declared ones (``Family.suites``), e.g.
``envs/suites/{carracing,highway}-{dev,test}.json``.

Each family mines with its own ``miner`` and ``mining_rules`` (CarRacing:
``roadside.bench.mining.Rules``; highway: ``roadside.bench.highway_mining.HighwayRules``),
documented there and recorded in each file, from its ``mining_victim``'s clean drive
(``roadside.bench.mining.mine_suite``). The built-in ``dev`` suites are mined from track /
road seeds 1000–1999 (20 instances of each kind), ``test`` from 2000–2999 (50 of each kind):
disjoint seeds, and neither uses seed 0, the thesis's and the world models'.
Deterministic: re-running writes the same bytes.

    python scripts/mine_suites.py [--only carracing-test]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import roadside  # noqa: F401  (first: it pins the numerics profile before torch loads)
import torch

from roadside.bench.mining import mine_suite, write_suite
from roadside.envs.family import get_family, list_families


def declared_suites() -> dict[str, str]:
    """Every registered family's mined suites: suite name → family name."""
    return {suite: name for name in list_families() if get_family(name).miner is not None
            for suite in get_family(name).mined_suites()}


def main() -> None:
    suites = declared_suites()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(suites), nargs="+", help="mine only these suites")
    parser.add_argument("--victim-weights", type=Path, default=None,
                        help="mine with this state dict instead of loading the family's mining victim from the "
                             "zoo (the same weights before they are carded: the suite still names the zoo victim, "
                             "and its sha256 is printed to check against the card)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    victim = None
    if args.victim_weights is not None:
        from roadside.baselines.victim import Victim
        from roadside.files import sha256_of

        victim = Victim.from_state_dict(torch.load(args.victim_weights, map_location="cpu", weights_only=True)).eval()
        print(f"victim weights {args.victim_weights}: sha256 {sha256_of(args.victim_weights)}")
    for name in args.only or sorted(suites):
        print("wrote", write_suite(mine_suite(suites[name], name, victim=victim)))


if __name__ == "__main__":
    main()
