"""The ``roadside`` command line: one sub-command per registry or job.

A bad argument is one line on stderr naming the value and what is accepted, exit status 2,
before any work starts: handlers check their options first, and the library's
``ValueError`` / ``KeyError`` (which already name both) are turned into that line here.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence

from roadside.numerics import PROFILES, child_environment, profile

# One module per sub-command in this package, imported only when that sub-command runs (so
# that ``roadside --help`` imports neither torch nor gymnasium): name → (module, help).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("roadside.cli.demo", "drive roadside/CarRacing-v0 with the expert and write an MP4"),
    "scenarios": ("roadside.cli.scenarios", "list the scenarios (or a suite's instances), or --show one as a PNG"),
    "victims": ("roadside.cli.victims", "list the shipped victim policies (or evaluate one)"),
    "attacks": ("roadside.cli.attacks", "list the registered attacks and their hyper-parameters"),
    "bench": ("roadside.cli.bench", "run the benchmark grid (resumable); 'thesis' and 'ablation' tables; "
                                    "'transfer': entries' textures on the other victims"),
    "evaluate": ("roadside.cli.evaluate", "evaluate a texture file (.npy or PNG) on a scenario, without fitting"),
    "leaderboard": ("roadside.cli.leaderboard", "build, show, compare or verify leaderboard entries"),
}
# Actions typed as if they were commands (``roadside verify``): argparse's "invalid choice" gets
# a hint naming the command they belong to.
HINTS: dict[str, str] = {action: f"leaderboard {action}" for action in ("verify", "show", "build", "compare")}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported and adds its arguments (every
    sub-command when ``command`` is ``"*"``; the others are listed by name and help)."""
    parser = argparse.ArgumentParser(
        prog="roadside",
        description="Benchmark physically realizable adversarial attacks on pixel driving agents.",
    )
    parser.add_argument("--numerics", choices=PROFILES, default=None,
                        help="the numerics profile (default pinned: the same floats on every x86-64 CPU; native: "
                             "each library's fastest kernels for this CPU, recorded as such). Accepted anywhere "
                             "on the command line")
    parser.add_argument("--fit-numerics", choices=PROFILES, default=None,
                        help="the fits' numerics profile (default native: fits run in fit workers on the CPU's "
                             "fastest kernels; pinned: refits that repeat across CPU classes of one vendor). "
                             "Scores always run under --numerics. Accepted anywhere")
    parser.add_argument("--plugin", action="append", default=None, metavar="PATH_OR_MODULE",
                        help="an attack file (my_attacks.py) or module whose @register_attack classes join the "
                             "registry, in the fit workers only; repeatable. Accepted anywhere")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=text, description=text)
        if command in (name, "*"):
            importlib.import_module(module).add_arguments(p)
    return parser


def _command(argv: list[str]) -> str | None:
    """The sub-command named on the command line (the first argument that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


GLOBAL_OPTIONS = ("--numerics", "--fit-numerics", "--plugin")  # accepted anywhere on the command line


def _split_globals(argv: list[str]) -> tuple[dict[str, list[str]], list[str]]:
    """The global options (``--numerics NAME``, ``--fit-numerics NAME``, ``--plugin REF``, or
    ``--option=VALUE``) wherever they stand, by option, and the other arguments."""
    found: dict[str, list[str]] = {}
    rest, k = [], 0
    while k < len(argv):
        arg = argv[k]
        if arg in GLOBAL_OPTIONS and k + 1 < len(argv):
            found.setdefault(arg, []).append(argv[k + 1])
            k += 2
            continue
        name, eq, value = arg.partition("=")
        if eq and name in GLOBAL_OPTIONS:
            found.setdefault(name, []).append(value)
        else:
            rest.append(arg)
        k += 1
    return found, rest


def _apply_fit_options(found: dict[str, list[str]]) -> str | None:
    """Set ``--fit-numerics`` and ``--plugin`` as the environment the fit workers inherit;
    the error line for a bad value, or None."""
    import os  # lazy: this path only

    from roadside.numerics import FIT_VARIABLE

    if "--fit-numerics" in found:
        name = found["--fit-numerics"][-1]
        if name not in PROFILES:
            return f"roadside: error: --fit-numerics {name!r} is not a profile; accepted: {', '.join(PROFILES)}"
        os.environ[FIT_VARIABLE] = name
    refs = []
    for ref in found.get("--plugin", []):
        looks_like_file = ref.endswith(".py") or os.sep in ref
        if looks_like_file and not os.path.isfile(ref):
            return f"roadside: error: --plugin {ref!r}: no such file (a .py file, or a module name such as my_pkg.attacks)"
        refs.append(os.path.abspath(ref) if looks_like_file else ref)
    if refs:
        old = os.environ.get("ROADSIDE_PLUGINS", "")
        os.environ["ROADSIDE_PLUGINS"] = os.pathsep.join([*filter(None, old.split(os.pathsep)), *refs])
    return None


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    found, rest = _split_globals(argv)
    wanted = found["--numerics"][-1] if "--numerics" in found else None
    problem = _apply_fit_options(found)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    if wanted is not None:
        if wanted not in PROFILES:
            print(f"roadside: error: --numerics {wanted!r} is not a profile; accepted: {', '.join(PROFILES)}",
                  file=sys.stderr)
            return 2
        if wanted != profile():  # the libraries read their switches at load: a fresh process
            import subprocess  # lazy: only this path starts a child

            env = {**child_environment(wanted), **{k: v for k, v in os.environ.items()
                                                   if k in ("ROADSIDE_FIT_NUMERICS", "ROADSIDE_PLUGINS")}}
            child = subprocess.Popen([sys.executable, "-m", "roadside", *rest], env=env)
            while True:
                try:  # Ctrl-C reaches the child too: it says what it kept; here we only wait for it
                    return child.wait()
                except KeyboardInterrupt:
                    continue
    parser = build_parser(_command(rest))
    if _command(rest) in HINTS.keys() - SUBCOMMANDS.keys():
        choices = ", ".join(map(repr, SUBCOMMANDS))
        parser.error(f"argument COMMAND: invalid choice: {_command(rest)!r} (choose from {choices}); "
                     f"did you mean `roadside {HINTS[_command(rest)]}`?")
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
