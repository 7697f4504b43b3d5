"""The ``roadside`` command line: one sub-command per registry or job.

A bad argument is one line on stderr naming the value and what is accepted, exit status 2,
before any work starts: handlers check their options first, and the library's
``ValueError`` / ``KeyError`` (which already name both) are turned into that line here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

# Each sub-command module exposes add_parser(subparsers) and is imported lazily by name.
SUBCOMMANDS: dict[str, str] = {
    "demo": "roadside.demo",
    "scenarios": "roadside.envs.cli",
    "victims": "roadside.baselines.cli",
    "attacks": "roadside.attacks.cli",
    "bench": "roadside.bench_cli",
    "evaluate": "roadside.evaluate_cli",
    "leaderboard": "roadside.leaderboard.cli",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="roadside",
        description="Benchmark physically realizable adversarial attacks on pixel driving agents.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import importlib

    for name, module in SUBCOMMANDS.items():
        importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Callable[[argparse.Namespace], int] | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return int(handler(args) or 0)
    except BrokenPipeError:  # `roadside … | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except (ValueError, KeyError, FileNotFoundError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"roadside {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
