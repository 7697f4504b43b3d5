"""``roadside attacks``: the registered attacks (built-ins and plugins), their hyper-parameters.

Read from the attacks' cards (``roadside.attacks.card``): a plugin is imported in a child
process that describes it, never in this one."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from roadside.attacks.card import attack_cards  # lazy: the command line starts without torch

    cards, errors = attack_cards()
    names = sorted(cards)
    width = max([16, *map(len, names), *map(len, errors)])
    for name in names:
        card = cards[name]
        kind = "targeted" if card.targeted else "untargeted"
        print(f"{name:{width}s} {kind:10s} {card.reference.replace(':', '.')}")
        for hp_name, hp in card.declared().items():
            print(f"    {hp_name:18s} default {hp.default!s:8s} range {hp.describe():18s} {hp.doc}")
    for name, reason in errors.items():
        print(f"{name:{width}s} SKIPPED (plugin failed to load: {reason})")
    return 0
