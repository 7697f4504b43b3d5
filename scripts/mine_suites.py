"""Write the mined suites: ``envs/suites/{carracing,highway}-{dev,test}.json``.

The rules are ``roadside.bench.mining.Rules`` (CarRacing) and
``roadside.bench.highway_mining.HighwayRules`` (highway), documented there and recorded in
each file. ``dev`` is mined from track / road seeds 1000–1999 (20 instances of each kind),
``test`` from 2000–2999 (50 of each kind): disjoint seeds, and neither uses seed 0, the
thesis's and the world models'. Deterministic: re-running writes the same bytes.

    python scripts/mine_suites.py [--only carracing-test]
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import torch

from roadside.baselines import load_victim
from roadside.bench.highway_mining import HighwayRules, mine_highway
from roadside.bench.mining import Rules, mine_carracing, rules_dict
from roadside.envs.suites import SUITES_DIR
from roadside.files import write_text_atomic

SUITES = {
    "carracing-dev": {"family": "carracing", "split": "dev", "seeds": (1000, 2000), "per_kind": 20},
    "carracing-test": {"family": "carracing", "split": "test", "seeds": (2000, 3000), "per_kind": 50},
    "highway-dev": {"family": "highway", "split": "dev", "seeds": (1000, 2000), "per_kind": 20},
    "highway-test": {"family": "highway", "split": "test", "seeds": (2000, 3000), "per_kind": 50},
}
VICTIMS = {"carracing": "carracing-ppo-bc", "highway": "highway-ppo-bc"}  # the victim whose clean drive is mined
MINERS = {"carracing": (mine_carracing, Rules), "highway": (mine_highway, HighwayRules)}


def suite_document(name: str, spec: dict, log=print) -> dict:
    mine, rules_class = MINERS[spec["family"]]
    rules = rules_class()
    victim = VICTIMS[spec["family"]]
    seed_key = "track_seeds" if spec["family"] == "carracing" else "road_seeds"
    rejected: Counter = Counter()
    start = time.perf_counter()
    scenarios = mine(name, range(*spec["seeds"]), spec["per_kind"], load_victim(victim), rules,
                     log=rejected, progress=log)
    log(f"{name}: {len(scenarios)} instances in {time.perf_counter() - start:.0f} s; rejected {dict(rejected)}")
    return {"version": 1, "suite": name, "family": spec["family"], "split": spec["split"], "victim": victim,
            seed_key: list(spec["seeds"]), "per_kind": spec["per_kind"], "rules": rules_dict(rules),
            "rejected": dict(sorted(rejected.items())), "scenarios": scenarios}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(SUITES), nargs="+", help="mine only these suites")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for name in args.only or sorted(SUITES):
        doc = suite_document(name, SUITES[name])
        path = write_text_atomic(SUITES_DIR / f"{name}.json", json.dumps(doc, indent=1) + "\n")
        print("wrote", path)


if __name__ == "__main__":
    main()
