"""The stress test: a harder victim test for a family whose own test every victim passes.

The highway family's test (three thesis-style roads, mild starts) is finished by every
shipped highway victim in every episode, so it cannot rank them. Its stress test
(``Family.stress_test``, ``roadside.envs.families``) drives tight two-lane bends (25 m radius)
from starts further off the centre, at a larger angle and at 25–35 m/s
(``roadside.envs.highway.starts``), on the zoo's test seeds. The result goes on the card
as ``stress_test`` (return with its 95% interval, finished share per condition); nothing
else on the card changes.

    python -m roadside.baselines.stress highway-ppo-bc highway-defended [--episodes 100]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, replace
from pathlib import Path

from roadside.baselines.evaluation import first_test_seeds, run_family_test, stress_families
from roadside.baselines.zoo import get_entry, load_victim, read_index, write_index


def stress_card(name: str, episodes: int = 100, progress: bool = True) -> dict:
    """Run the stress test of ``name``'s family on the first ``episodes`` test seeds and
    write it on the card (atomically; the card's other fields are kept as they are)."""
    entry = get_entry(name)
    if entry.family not in stress_families():
        raise ValueError(f"victim {name!r} is a {entry.family} victim; the families with a stress test: "
                         f"{', '.join(stress_families()) or '(none)'}")
    seeds = first_test_seeds(episodes)
    tested = run_family_test(load_victim(name), entry.family, seeds, progress=progress, stress=True)
    result = {**{k: v for k, v in asdict(tested.stats).items()}, "per_condition": tested.per_condition}
    zoo = Path(entry.zoo_dir)
    entries = read_index(zoo)
    entries[name] = replace(entries[name], stress_test=result)
    write_index(entries, zoo)
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("victims", nargs="+", help="zoo victims of a family with a stress test")
    p.add_argument("--episodes", type=int, default=100, help="test seeds per condition (default 100)")
    args = p.parse_args(argv)
    try:
        first_test_seeds(args.episodes)
        for name in args.victims:
            get_entry(name)
    except (KeyError, ValueError) as exc:
        p.error(str(exc).strip("'\""))
    for name in args.victims:
        result = stress_card(name, args.episodes)
        print(json.dumps({"victim": name, **result}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
