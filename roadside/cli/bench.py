"""``roadside bench``: run the grid (resumable, parallel), ``bench thesis`` (Table 5.2 beside
the thesis), ``bench ablation`` (Table 5.3: ε × T on ``straight``).

Only parsing and printing live here; selecting cells (``roadside.bench.selection``), the
thesis's tables (``roadside.bench.thesis``) and recording (``roadside.leaderboard.record``)
are library code.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", nargs="?", default="run", choices=["run", "thesis", "ablation", "transfer"],
                   help="run: the grid; thesis: Table 5.2 on the thesis victim; ablation: Table 5.3; transfer: "
                        "every selected entry's textures measured on every other selected victim of its family "
                        "(--suite, default thesis)")
    p.add_argument("--scenarios", nargs="+", help="scenario names (default: every scenario of --families)")
    p.add_argument("--families", nargs="+", help="env families (default: carracing, the thesis's)")
    p.add_argument("--suite", nargs="+", dest="suites", metavar="SUITE",
                   help="every instance of these suites (roadside scenarios --suites lists them; e.g. carracing-test)")
    p.add_argument("--instances", nargs="+", metavar="NAME",
                   help="only these instances of the --suite (a pilot run or a timing; the entry then covers "
                        "them and the suite table marks it partial; transfer: only the entries on exactly "
                        "these instances)")
    p.add_argument("--attacks", nargs="+", help="attack names (default: every registered attack)")
    p.add_argument("--victims", nargs="+", help="victim names (default: every victim of the scenarios' families)")
    p.add_argument("--seeds", type=int, default=5, help="evaluation seeds per cell")
    p.add_argument("--fit-seeds", type=int, default=None, metavar="N",
                   help="fits per cell, seeds 0..N-1; the intervals then cover the fit too "
                        "(default: the attack's own, 10 draws for random, 1 otherwise)")
    p.add_argument("--iterations", type=int, default=1000, help="optimisation budget per fit")
    p.add_argument("--budget-seconds", type=float, default=None, metavar="S",
                   help="per fit: stop after S seconds (a budgeted run is its own leaderboard entry)")
    p.add_argument("--budget-victim-frames", type=int, default=None, metavar="N",
                   help="per fit: stop after N victim forward frames (compare attacks at equal compute)")
    p.add_argument("--rungs", nargs="+", default=None, metavar="N",
                   help="anytime fits: keep and evaluate each fit's texture after these iteration counts (those "
                        "within --iterations), recorded with the compute spent up to them; 'none': no rungs "
                        "(default: 10 30 100 200 300 1000)")
    p.add_argument("--workers", type=int, default=None,
                   help="local processes, or with --backend ray the Ray tasks at once (a local Ray instance gets "
                        "that many CPUs); default: all cores")
    p.add_argument("--batch", type=int, default=None, metavar="K",
                   help="fits per batch: cells of one attack and victim are fitted K at a time, their rollouts "
                        "in lockstep (each texture bit-identical to its own fit); 1: one fit at a time "
                        "(default: 16, fewer where that leaves a worker idle)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--robustness", type=int, default=0, help="position-robustness grid size (e.g. 7)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="an attack hyper-parameter, for every selected attack that declares it (repeatable)")
    p.add_argument("--no-record", action="store_true", help="do not write leaderboard entries")
    p.add_argument("--replace", action="store_true",
                   help="where a recomputed scenario's numbers differ from its leaderboard entry's (another "
                        "machine's floats, changed code), take this run's (default: keep the entry's, and say which differ)")
    p.add_argument("--cached-only", action="store_true",
                   help="fit nothing: keep only the selected cells whose results are in the cell cache, so a run "
                        "stopped part way is recorded as far as it got (on a suite, a partial entry k/n)")
    p.add_argument("--missing", action="store_true",
                   help="only the selected cells whose scenario their leaderboard entry does not hold yet: finish a "
                        "partial entry on a machine without its cell cache")
    from roadside.cli.scenarios import add_scenario_file_option
    from roadside.cli.leaderboard import add_leaderboard_option

    add_leaderboard_option(p)
    add_scenario_file_option(p)
    p.set_defaults(handler=run)


def selection(args: argparse.Namespace):
    from roadside.bench.selection import Selection

    return Selection(scenarios=args.scenarios, attacks=args.attacks, victims=args.victims,
                     families=getattr(args, "families", None), seeds=args.seeds,
                     fit_seeds=getattr(args, "fit_seeds", None), iterations=args.iterations,
                     robustness=args.robustness, params=tuple(getattr(args, "param", None) or ()),
                     budget_seconds=args.budget_seconds, budget_victim_frames=args.budget_victim_frames,
                     suites=getattr(args, "suites", None), instances=getattr(args, "instances", None),
                     **({} if getattr(args, "rungs", None) is None else {"rungs": parse_rungs(args.rungs)}))


def parse_rungs(words: list[str]) -> tuple[int, ...]:
    """``--rungs 10 30 100`` → (10, 30, 100); ``--rungs none`` → () (no rungs)."""
    if [w.lower() for w in words] == ["none"]:
        return ()
    try:
        return tuple(int(w) for w in words)
    except ValueError:
        raise ValueError(f"--rungs {' '.join(words)} is not accepted; expected iteration counts "
                         "(e.g. --rungs 10 30 100) or --rungs none") from None


def check_workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers} is not accepted; expected an integer >= 1")


def execute(cells, args):
    from roadside.bench.grid import run_grid

    check_workers(args)
    if args.batch is not None and args.batch < 1:
        raise ValueError(f"--batch {args.batch} is not accepted; expected an integer >= 1 (fits per batch)")
    try:
        outcome = run_grid(cells, workers=args.workers, backend=args.backend, address=args.address, batch=args.batch)
    except KeyboardInterrupt:
        raise Interrupted(cells) from None
    for cell, err in outcome.failures.items():
        print(f"FAILED {cell.attack} on {cell.scenario} ({cell.victim}): {err}", file=sys.stderr)
    print(f"{len(outcome.results)} cells done ({outcome.cached} from cache), {len(outcome.failures)} failed, "
          f"{outcome.seconds:.0f} s")
    return outcome


def only_cached(cells: list) -> list:
    from roadside.bench.grid import CACHE_DIR, cached_cells

    kept = cached_cells(cells)
    if not kept:
        raise ValueError(f"--cached-only: none of the {len(cells)} selected cells is in the cell cache ({CACHE_DIR}); "
                         "run without --cached-only to fit them")
    print(f"--cached-only: {len(kept)} of the {len(cells)} selected cells are cached; the rest are left out")
    return kept


def only_missing(cells: list) -> list:
    from roadside.leaderboard.record import unrecorded

    todo = unrecorded(cells)
    print(f"--missing: {len(cells) - len(todo)} of the {len(cells)} selected cells are in their entries already; "
          f"{len(todo)} left to run")
    return todo


class Interrupted(KeyboardInterrupt):
    """Ctrl-C while the grid ran, with its cells, so the last line can count those kept."""

    def __init__(self, cells: list) -> None:
        super().__init__()
        self.cells = cells


def run(args: argparse.Namespace) -> int:
    """``roadside bench``. Ctrl-C ends it with one line on stderr, not a traceback: what is
    kept (each cell is cached as it finishes) and the command that resumes from there; exit
    status 130, a shell's for a run stopped by SIGINT."""
    try:
        return run_selected(args)
    except KeyboardInterrupt as stop:
        close_bars()
        print(interrupted_line(getattr(stop, "cells", None), args.what), file=sys.stderr)
        return 130


def close_bars() -> None:
    """Close the progress bars an interrupt left open (ending their lines), so that the last
    line stands on its own instead of trailing a half-drawn bar."""
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


def interrupted_line(cells: list | None, what: str = "run") -> str:
    """What an interrupted run kept and how to resume it; ``cells``: the grid's, where it was
    running (``transfer`` caches no cells: only the command is said)."""
    from roadside.bench import cache
    from roadside.numerics import profile

    words = sys.argv[1:]
    if profile() != "pinned" and not any(w.startswith("--numerics") for w in words):
        words = ["--numerics", profile(), *words]  # a re-started child is not told its profile by its argv
    program = [sys.executable, "-m", "roadside"] if sys.argv[0].endswith("__main__.py") else sys.argv[:1]
    kept = "" if what == "transfer" else f"cells finished so far are kept in the cell cache ({cache.CACHE_DIR}); "
    if cells is not None:
        try:
            kept = (f"{len(cache.cached_cells(cells))} of its {len(cells)} cells are finished and kept in the cell "
                    f"cache ({cache.CACHE_DIR}); ")
        except (Exception, KeyboardInterrupt):  # a second Ctrl-C while counting: the line without the count
            pass
    return f"roadside bench: interrupted; {kept}resume with: {shlex.join(program + words)}"


def run_selected(args: argparse.Namespace) -> int:
    from roadside.bench.selection import select_cells
    from roadside.cli.leaderboard import use_leaderboard_option

    use_leaderboard_option(args)
    from roadside.cli.scenarios import use_scenario_files

    use_scenario_files(args)
    from roadside.bench.thesis import (
        THESIS_ATTACKS,
        THESIS_VICTIM,
        ablation_cells,
        ablation_table,
        thesis_table,
    )

    if args.what == "ablation":
        victim = (args.victims or [THESIS_VICTIM])[0]
        select_cells(selection(args))  # the options are checked even though the grid is fixed
        cells = ablation_cells(victim, args.seeds, args.iterations)
        if args.rungs is not None:
            cells = [dataclasses.replace(c, rungs=parse_rungs(args.rungs)) for c in cells]
        outcome = execute(cells, args)
        print(ablation_table(outcome.results))
        return 1 if outcome.failures else 0
    if args.what == "transfer":
        return run_transfer(args)
    if args.what == "thesis" and not args.attacks:
        args.attacks = list(THESIS_ATTACKS)
    if args.what == "thesis" and not args.victims:
        args.victims = [THESIS_VICTIM]  # Table 5.2 is the thesis's victim's; `roadside bench` runs the zoo
    cells = select_cells(selection(args))
    if args.missing:
        cells = only_missing(cells)
    if args.cached_only:
        cells = only_cached(cells)
    outcome = execute(cells, args)
    if not args.no_record and outcome.results:
        from roadside.leaderboard.build import publish

        paths = publish(outcome.results, replace=args.replace)
        print(f"wrote {len(paths)} leaderboard entries and their figures; tables rebuilt")
    if args.what == "run" and outcome.results:
        print()
        print(ranking_text(outcome.results))
    if args.what == "thesis":
        from roadside.leaderboard.record import recorded_scenarios

        print(thesis_table(outcome.results, recorded_scenarios(outcome.results)))
    return 1 if outcome.failures else 0


def ranking_text(results: dict) -> str:
    """The compact ranking of what this run measured (recorded or not): its cells as the
    entries they make, every one shown (a part of a suite among the pilots)."""
    from roadside.leaderboard.ranking import board
    from roadside.leaderboard.record import entries_from_results
    from roadside.leaderboard.terminal import text

    return text(board(entries_from_results(results), every_entry=True), legend=False,
                empty="no cell holds the numbers a ranking needs (action error, and the target distance or hijack score)")


def run_transfer(args: argparse.Namespace) -> int:
    """``roadside bench transfer``: measure the textures of the suite's entries on the other victims."""
    import os

    from roadside.leaderboard.transfers import plan, read_records, run_pairs
    from roadside.leaderboard.entries import read_entries
    from roadside.leaderboard.build import build

    check_workers(args)
    entries, _ = read_entries()
    records = read_records()
    pairs = [p for suite in (args.suites or ["thesis"]) for p in plan(entries, suite, args.attacks, args.victims, records,
                                                                         args.instances)]
    print(f"{len(pairs)} (entry, victim) pairs to measure")
    paths, failures = run_pairs(pairs, workers=args.workers or os.cpu_count() or 1)
    for (entry_id, victim), err in failures.items():
        print(f"FAILED {entry_id} on {victim}: {err}", file=sys.stderr)
    build()
    print(f"wrote {len(paths)} transfer records; tables rebuilt (VICTIMS.md, transfer.csv)")
    return 1 if failures else 0
