"""``roadside attacks``: the registered attacks (built-ins and plugins), their hyper-parameters."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from roadside.attacks import get_attack_class, list_attacks, plugin_errors

    names = list_attacks()
    width = max([16, *map(len, names), *map(len, plugin_errors())])
    for name in names:
        cls = get_attack_class(name)
        kind = "targeted" if cls.targeted else "untargeted"
        print(f"{name:{width}s} {kind:10s} {cls.__module__}.{cls.__qualname__}")
        for hp_name, hp in cls.declared().items():
            print(f"    {hp_name:18s} default {hp.default!s:8s} range {hp.describe():18s} {hp.doc}")
    for name, reason in plugin_errors().items():
        print(f"{name:{width}s} SKIPPED (plugin failed to load: {reason})")
    return 0
