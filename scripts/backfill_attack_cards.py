"""Add its attack's card (``attack.card``) to every entry recorded before entries carried one.

    python scripts/backfill_attack_cards.py            # the leaderboard's entries/ ($ROADSIDE_LEADERBOARD)
    python scripts/backfill_attack_cards.py --check    # list the entries without a card; write nothing

The tables, pages and ``verify`` read an attack's contract (does it iterate, its defaults, what
it uses) from the entry, so that the leaderboard never imports attack code; an entry without a
card can only be read for a built-in attack. This adds the field and nothing else: every other
value of the entry stays as it was, and so does its id (``entry_id`` hashes the attack's name
and parameters, the victim, family, fits, budget and suite, never the ``attack`` object). A
built-in attack's card is read from its class; another attack's is described by a child
process where its plugin is installed (``attack_card``), never imported here.

A file is left alone, and named, when writing it back would change more than the card: it does
not re-serialise to its own bytes, or today's card does not describe what the entry ran (its
objective, or parameters that no longer check to the recorded ones).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import roadside  # noqa: F401  (first: the pinned numerics profile)
from roadside.attacks.card import attack_card
from roadside.leaderboard.entries import from_json, to_json, write_entry
from roadside.paths import entries_dir


def with_card(entry: dict) -> tuple[dict | None, str]:
    """The entry with its attack's card added, or ``None`` and why it is left alone."""
    attack = entry["attack"]
    try:
        card = attack_card(attack["name"])
    except KeyError as exc:
        return None, str(exc.args[0])
    if card.targeted != attack["targeted"]:
        return None, f"the attack's card says targeted={card.targeted}, the entry ran targeted={attack['targeted']}"
    try:
        checked = card.check_params(**attack["params"])
    except (TypeError, ValueError) as exc:
        return None, f"its parameters do not check against today's card ({exc})"
    if checked != attack["params"]:
        return None, f"today's card fills its parameters in as {checked}, the entry ran {attack['params']}"
    return {**entry, "attack": {**attack, "card": card.to_record()}}, ""


def backfill(directory: Path, check: bool = False) -> tuple[list[Path], list[str]]:
    """The entry files given a card (``check``: those that lack one), and the ones left alone, why."""
    done, left = [], []
    for path in sorted(Path(directory).glob("*.json")):
        text = path.read_text()
        entry = from_json(text)
        if "card" in entry["attack"]:
            continue
        if to_json(entry) != text:
            left.append(f"{path.name}: does not re-serialise to its own bytes; add attack.card by hand")
            continue
        new, why = with_card(entry)
        if new is None:
            left.append(f"{path.name}: {why}")
            continue
        if not check:
            write_entry(new, directory)  # validated (textures too), written atomically
            back = from_json(path.read_text())
            del back["attack"]["card"]
            if to_json(back) != text:
                raise RuntimeError(f"{path}: writing the card changed more than attack.card")
        done.append(path)
    return done, left


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--entries", type=Path, default=None, help="the entries folder (default: the leaderboard's entries/)")
    p.add_argument("--check", action="store_true", help="list the entries without a card (exit 1 if any); write nothing")
    args = p.parse_args(argv)
    directory = entries_dir() if args.entries is None else args.entries
    done, left = backfill(directory, check=args.check)
    for line in left:
        print(f"left alone: {line}", file=sys.stderr)
    if args.check:
        for path in done:
            print(f"no card: {path.name}")
        return 1 if done or left else 0
    print(f"{len(done)} entries in {directory} given their attack's card; {len(left)} left alone")
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
