"""The ``roadside`` command line: one sub-command per registry or job.

A bad argument is one line on stderr naming the value and what is accepted, exit status 2,
before any work starts: handlers check their options first, and the library's
``ValueError`` / ``KeyError`` (which already name both) are turned into that line here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from roadside.numerics import PROFILES, child_environment, profile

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
    parser.add_argument("--numerics", choices=PROFILES, default=None,
                        help="the numerics profile (default pinned: the same floats on every x86-64 CPU; native: "
                             "each library's fastest kernels for this CPU, recorded as such). Accepted anywhere "
                             "on the command line")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    import importlib

    for name, module in SUBCOMMANDS.items():
        importlib.import_module(module).add_parser(sub)
    return parser


def _split_numerics(argv: list[str]) -> tuple[str | None, list[str]]:
    """``--numerics NAME`` (or ``--numerics=NAME``) wherever it stands, and the other arguments."""
    rest, name, k = [], None, 0
    while k < len(argv):
        arg = argv[k]
        if arg == "--numerics" and k + 1 < len(argv):
            name, k = argv[k + 1], k + 2
            continue
        if arg.startswith("--numerics="):
            name = arg.split("=", 1)[1]
        else:
            rest.append(arg)
        k += 1
    return name, rest


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    wanted, rest = _split_numerics(argv)
    if wanted is not None:
        if wanted not in PROFILES:
            print(f"roadside: error: --numerics {wanted!r} is not a profile; accepted: {', '.join(PROFILES)}",
                  file=sys.stderr)
            return 2
        if wanted != profile():  # the libraries read their switches at load: a fresh process
            import subprocess

            return subprocess.run([sys.executable, "-m", "roadside", *rest],
                                  env=child_environment(wanted)).returncode
    parser = build_parser()
    args = parser.parse_args(rest)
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
