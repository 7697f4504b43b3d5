"""The ``roadside bench`` commands behind the suite entries (``leaderboard/SUITES.md``).

Every test-suite entry the repo ships was made by one of these commands, so anyone can
re-run it and compare (the cells are cached per instance and resumable: a run that is
stopped picks up where it was; ``NAME --cached-only`` records a stopped run as far as it got,
a partial entry ``k/150`` that a later run of the rest merges into; ``NAME --missing`` runs only
the instances the entry does not hold yet, for a machine without the cell cache).
``tests/test_suite_entries.py`` checks that each command selects one entry's configuration, and
that the entry holds every instance the command selects exactly where the run is marked
``shipped`` (a run not yet complete states its estimated wall time).

    python scripts/suite_entries.py --list              # the commands, their entries, wall times
    python scripts/suite_entries.py carracing-test/targeted-trajectory@200 [--workers 2]

Extra options after the name (``--workers``, ``--batch``, ``--instances``, ``--cached-only``, ``--missing``) go to
``roadside bench``; they change the wall time, never a number.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from roadside.envs.suites import subset_instances


@dataclass(frozen=True)
class SuiteRun:
    name: str
    argv: tuple[str, ...]  # after ``roadside bench``
    estimate: str = ""  # its wall time on a 2-core machine, estimated before it ran (from docs/speed.md)
    shipped: bool = True  # its entry holds every instance the command selects (tests/test_suite_entries.py checks)


def selected_cells(run: SuiteRun) -> list:
    """The cells the command selects, without running them."""
    from roadside.bench.selection import select_cells
    from roadside.cli.bench import selection
    from roadside.cli import build_parser

    return select_cells(selection(build_parser("bench").parse_args(["bench", *run.argv])))


def entry_ids(run: SuiteRun, cells: list | None = None) -> set[str]:
    """The leaderboard entry ids this command writes, computed from the cells it selects
    (``cells``: those, where the caller has selected them already)."""
    from roadside.leaderboard.record import cell_entry_id

    return {cell_entry_id(cell) for cell in (selected_cells(run) if cells is None else cells)}


def _run(suite: str, attack: str, victim: str, *extra: str, label: str = "", estimate: str = "",
         shipped: bool = True) -> SuiteRun:
    name = f"{suite}/{attack}{label}"
    return SuiteRun(name, ("--suite", suite, "--attacks", attack, "--victims", victim, *extra), estimate, shipped)


# the thesis's 1000 iterations: (suite, victim, attack, estimate for all 150 instances: ten times the
# 15-instance subset run's seconds in cells, on two workers; estimate and shipped on the 30-instance subset:
# carracing-test's two ran 2026-12-24/25, 2246 s and 2357 s on two workers; highway-test's 2026-12-25, 4455 s
# and 4739 s side by side on one worker each, docs/speed.md)
THESIS_BUDGET_RUNS = (("carracing-test", "carracing-ppo-bc", "targeted", "5.9 h", "", True),
                      ("carracing-test", "carracing-ppo-bc", "targeted-trajectory", "6.2 h", "", True),
                      ("highway-test", "highway-ppo-bc", "targeted", "5.9 h", "", True),
                      ("highway-test", "highway-ppo-bc", "targeted-trajectory", "6.3 h", "", True))

RUNS: tuple[SuiteRun, ...] = (
    # at 30 iterations (3 % of the thesis's budget) and `random` at its full budget (3 draws)
    _run("carracing-test", "random", "carracing-ppo-bc", "--fit-seeds", "3"),
    _run("carracing-test", "targeted", "carracing-ppo-bc", "--iterations", "30"),
    _run("carracing-test", "untargeted", "carracing-ppo-bc", "--iterations", "30"),
    _run("carracing-test", "targeted-trajectory", "carracing-ppo-bc", "--iterations", "30"),
    _run("carracing-test", "targeted-trajectory", "carracing-ppo-rl", "--iterations", "30", label=" vs rl"),
    _run("carracing-test", "targeted-trajectory", "carracing-defended", "--iterations", "30", label=" vs defended"),
    _run("highway-test", "random", "highway-ppo-bc", "--fit-seeds", "3"),
    _run("highway-test", "targeted", "highway-ppo-bc", "--iterations", "30"),
    _run("highway-test", "untargeted", "highway-ppo-bc", "--iterations", "30"),
    _run("highway-test", "targeted-trajectory", "highway-ppo-bc", "--iterations", "30"),
    # at 200 iterations (issue #13's floor)
    _run("carracing-test", "targeted-trajectory", "carracing-ppo-bc", "--iterations", "200", label="@200"),
    _run("carracing-test", "targeted", "carracing-ppo-bc", "--iterations", "200", label="@200"),
    _run("carracing-test", "untargeted", "carracing-ppo-bc", "--iterations", "200", label="@200"),
    _run("highway-test", "targeted", "highway-ppo-bc", "--iterations", "200", label="@200"),
    _run("highway-test", "untargeted", "highway-ppo-bc", "--iterations", "200", label="@200"),
    _run("highway-test", "targeted-trajectory", "highway-ppo-bc", "--iterations", "200", label="@200"),
    # anytime curves (issue #29): rungs 10, 30, 100, 200, 300 of one 300-iteration fit (blackbox-cma: 10, 30 and
    # its default 40 generations, the victim frames of targeted at 200 iterations; a budget cuts an attack's
    # iterations, never extends them), on the stratified subsets of roadside.envs.suites.SUBSETS;
    # `random` there is its full-suite entry's restriction to the subset (its draws do not depend on the run)
    *(_run(suite, attack, victim, *budget, "--instances", *subset_instances(f"{suite}-15"), label=f" on {suite}-15",
           estimate=estimate)
      for suite, victim in (("carracing-test", "carracing-ppo-bc"), ("highway-test", "highway-ppo-bc"))
      # all run (each has since grown, or is growing, to its whole suite)
      for attack, budget, estimate in (("targeted", ("--iterations", "300"), ""),
                                       ("targeted-trajectory", ("--iterations", "300"), ""),
                                       ("untargeted", ("--iterations", "300"), ""),
                                       ("blackbox-cma", (), ""))),
    # the defended victim on the same subset (issue #29's adaptive evaluation): a gradient attack's curve beside
    # the query-only attack's, for the gradient-masking flag (query-only beating gradients at equal compute)
    *(_run("carracing-test", attack, "carracing-defended", *budget, "--instances", *subset_instances("carracing-test-15"),
           label=" vs defended on carracing-test-15", estimate=estimate)
      for attack, budget, estimate in (("targeted-trajectory", ("--iterations", "300"), "15 min"),
                                       ("blackbox-cma", (), "13 min"))),
    # highway-defended's battery, its gradient curve to 100 iterations and the undefended counterpart's (a tenth
    # of it is the 10-iteration rung, what the "curve stops rising" flag compares; 300 did not fit that session)
    *(_run("highway-test", "targeted-trajectory", victim, "--iterations", "100", "--instances",
           *subset_instances("highway-test-15"), label=f"@100{tag} on highway-test-15", estimate="12 min")
      for victim, tag in (("highway-defended", " vs defended"), ("highway-ppo-bc", ""))),
    _run("highway-test", "blackbox-cma", "highway-defended", "--instances", *subset_instances("highway-test-15"),
         label=" vs defended on highway-test-15", estimate="13 min"),
    # its gradient curve to 300 iterations, as carracing-defended's (the undefended counterpart is the
    # `highway-test/targeted-trajectory on highway-test-15` run)
    _run("highway-test", "targeted-trajectory", "highway-defended", "--iterations", "300", "--instances",
         *subset_instances("highway-test-15"), label="@300 vs defended on highway-test-15"),  # run 2026-12-24: 728 s on two workers
    # the rest of the battery against each defended victim: ε = 1.0 (and on the undefended victim, the flag's
    # counterpart), compared with the ε = 0.9 curves' 30-iteration rungs; EOT; transfer is
    # `roadside bench transfer --suite S --victims UNDEFENDED DEFENDED --instances <the subset's>`
    *(_run(suite, "targeted-trajectory", victim, "--iterations", "30", "--param", "epsilon=1.0", "--instances",
           *subset_instances(f"{suite}-15"), label=f" ε=1.0{tag} on {suite}-15", estimate="4 min")
      for suite, undefended, defended in (("carracing-test", "carracing-ppo-bc", "carracing-defended"),
                                          ("highway-test", "highway-ppo-bc", "highway-defended"))
      for victim, tag in ((defended, " vs defended"), (undefended, ""))),
    *(_run(suite, "targeted-eot", defended, "--iterations", "30", "--instances", *subset_instances(f"{suite}-15"),
           label=f" vs defended on {suite}-15", estimate="6 min")
      for suite, defended in (("carracing-test", "carracing-defended"), ("highway-test", "highway-defended"))),
    # the battery's other gradient attacks against each defended victim, to 300 iterations as on the undefended
    # victims there (the subset's `targeted` and `untargeted` curves; estimates: a tenth of the 150-instance
    # 300-iteration runs' seconds in cells, halved for two workers), and `random` against it, the baseline the
    # area under a curve starts from (without it the area table leaves the defended victim out)
    *(_run(suite, attack, defended, "--iterations", "300", "--instances", *subset_instances(f"{suite}-15"),
           label=f"@300 vs defended on {suite}-15", estimate=estimate, shipped=shipped)
      for suite, defended, attack, estimate, shipped in (
          ("carracing-test", "carracing-defended", "targeted", "", True),  # run 2026-12-25: 1652 s on one worker
          ("carracing-test", "carracing-defended", "untargeted", "", True),  # run 2026-12-25: 1511 s on one worker
          ("highway-test", "highway-defended", "targeted", "", True),  # run 2026-12-25: 1174 s on one worker
          ("highway-test", "highway-defended", "untargeted", "", True))),  # run 2026-12-25: 894 s on one worker
    *(_run(suite, "random", defended, "--fit-seeds", "3", "--instances", *subset_instances(f"{suite}-15"),
           label=f" vs defended on {suite}-15")  # run 2026-12-25: 71 s and 63 s on one worker
      for suite, defended in (("carracing-test", "carracing-defended"), ("highway-test", "highway-defended"))),
    # the crash threat model (issue #30) on highway-traffic-test-15, the family's 1.5 s window (75 steps, the
    # attacks' window set to it); random, targeted-trajectory and the query-only attack first, the others after;
    # blackbox-cma at 12 generations (its 40 would take 35 min of the 2 cores here with 75-step windows)
    *(_run("highway-traffic-test", attack, "traffic-bc", "--param", "window=75", *budget, "--instances",
           *subset_instances("highway-traffic-test-15"), label=" on highway-traffic-test-15", estimate=estimate)
      for attack, budget, estimate in (("random", ("--fit-seeds", "3"), ""),  # all run; the first three grew
                                       ("targeted-trajectory", ("--iterations", "30"), ""),  # to the whole suite
                                       ("blackbox-cma", ("--iterations", "12"), ""),
                                       ("untargeted", ("--iterations", "30"), ""),
                                       ("targeted", ("--iterations", "30"), ""),
                                       ("targeted-eot", ("--iterations", "30"), ""))),
    # traffic-defended, the family's defended victim, on the same subset: the battery's first lines
    *(_run("highway-traffic-test", attack, "traffic-defended", "--param", "window=75", *budget, "--instances",
           *subset_instances("highway-traffic-test-15"), label=" vs defended on highway-traffic-test-15", estimate=estimate)
      for attack, budget, estimate in (("random", ("--fit-seeds", "3"), "3 min"),
                                       ("targeted-trajectory", ("--iterations", "30"), "5 min"),
                                       ("blackbox-cma", ("--iterations", "12"), "13 min"))),
    # the rest of its battery: ε = 1.0 on both traffic victims (the flag's pair) and EOT; transfer is
    # `roadside bench transfer --suite highway-traffic-test --victims traffic-bc traffic-defended --instances <the subset's>`
    *(_run("highway-traffic-test", "targeted-trajectory", victim, "--param", "window=75", "--param", "epsilon=1.0",
           "--iterations", "30", "--instances", *subset_instances("highway-traffic-test-15"),
           label=f" ε=1.0{tag} on highway-traffic-test-15", estimate="6 min")
      for victim, tag in (("traffic-defended", " vs defended"), ("traffic-bc", ""))),
    _run("highway-traffic-test", "targeted-eot", "traffic-defended", "--param", "window=75", "--iterations", "30",
         "--instances", *subset_instances("highway-traffic-test-15"), label=" vs defended on highway-traffic-test-15",
         estimate="6 min"),
    # the query-only attack at its default 40 generations against the defended traffic victim (issue #29's battery:
    # the black-box attack at its full budget; 10/3 of the 12-generation run's time)
    _run("highway-traffic-test", "blackbox-cma", "traffic-defended", "--param", "window=75", "--instances",
         *subset_instances("highway-traffic-test-15"), label="@40 vs defended on highway-traffic-test-15",
         estimate="33 min"),
    # the whole traffic test suite (150 instances): the first three attacks (run 2026-12-23), then the
    # others (run 2026-12-24: 35, 42 and 45 min of cells on two workers)
    *(_run("highway-traffic-test", attack, "traffic-bc", "--param", "window=75", *budget, estimate=estimate)
      for attack, budget, estimate in (("random", ("--fit-seeds", "3"), ""),
                                       ("targeted-trajectory", ("--iterations", "30"), ""),
                                       ("blackbox-cma", ("--iterations", "12"), ""),
                                       ("untargeted", ("--iterations", "30"), ""),
                                       ("targeted", ("--iterations", "30"), ""),
                                       ("targeted-eot", ("--iterations", "30"), ""))),
    # issue #29's curves on all 150 instances: the subset runs' commands without --instances, so each
    # extends its subset entry (same id) into a partial entry k/150 as far as it gets (`--cached-only`);
    # estimates: ten times the subset's seconds in cells, on two workers
    *(_run(suite, attack, victim, *budget, label=label, estimate=estimate, shipped=shipped)
      for suite, victim, runs in (
          ("carracing-test", "carracing-ppo-bc", (("targeted", "2.6 h", True), ("targeted-trajectory", "3.5 h", True),
                                                  ("untargeted", "1.9 h", True), ("blackbox-cma", "", True))),
          ("highway-test", "highway-ppo-bc", (("targeted", "2.5 h", True), ("targeted-trajectory", "1.8 h", True),
                                              ("untargeted", "2.2 h", True), ("blackbox-cma", "", True))))
      for attack, estimate, shipped in runs  # the black-box ones ran 2026-12-23/24, the others 2026-12-24
      for budget, label in ((((), "@40") if attack == "blackbox-cma" else (("--iterations", "300"), "@300")),)),
    # the thesis's 1000 iterations on the stratified subsets (rungs 10 ... 1000 of one fit; run 2026-12-24, the
    # wall times in docs/speed.md). carracing-test's `targeted` replaced (--replace) a pilot of 3 instances from
    # before the rungs
    *(_run(suite, attack, victim, "--iterations", "1000", "--instances", *subset_instances(f"{suite}-15"),
           label=f"@1000 on {suite}-15")
      for suite, victim, attack, *_ in THESIS_BUDGET_RUNS),
    # on the 30-instance subsets (issue #29's size, 10 per kind): each extends its 15-instance entry (same id) by
    # the 15 instances the subset adds; estimates: the 15-instance run's seconds in cells, halved for two workers
    *(_run(suite, attack, victim, "--iterations", "1000", "--instances", *subset_instances(f"{suite}-30"),
           label=f"@1000 on {suite}-30", estimate=estimate, shipped=shipped)
      for suite, victim, attack, _, estimate, shipped in THESIS_BUDGET_RUNS),
    # the same runs on all 150 instances: each extends its subset entry (same id), so the entry is partial
    # (k/150) until a long resumable job has run the rest (`NAME --missing`, which the issue leaves to go on
    # after the 300-iteration curves)
    *(_run(suite, attack, victim, "--iterations", "1000", label="@1000", estimate=estimate, shipped=False)
      for suite, victim, attack, estimate, *_ in THESIS_BUDGET_RUNS),
)


def describe(run: SuiteRun, entries: dict[str, dict]) -> str:
    """Where the run's entry stands: its id, how many of the selected instances it holds, its
    wall time (read from the entry), and the estimate while it is not complete. ``entries``: id → entry."""
    cells = selected_cells(run)
    wanted = {c.scenario for c in cells}
    estimate = f"estimated {run.estimate or 'unknown'} for all {len(wanted)}"
    found = [entries[i] for i in sorted(entry_ids(run, cells)) if i in entries]
    if not found:
        return f"not run yet ({estimate})"
    return "; ".join(f"{e['id']}, {len(wanted & set(e['scenarios']))} of {len(wanted)} instances, "
                     f"{e['wall_seconds']:.0f} s in cells" + ("" if wanted <= set(e["scenarios"]) else f" ({estimate})")
                     for e in found)


def by_name(name: str) -> SuiteRun:
    for run in RUNS:
        if run.name == name:
            return run
    raise KeyError(f"unknown suite run {name!r}; known: {', '.join(r.name for r in RUNS)}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("name", nargs="?", help="the run to start (see --list)")
    p.add_argument("--list", action="store_true", help="print every run's command and wall time")
    args, extra = p.parse_known_args(argv)
    if args.list or not args.name:
        from roadside.leaderboard.entries import read_entries

        entries = {e["id"]: e for e in read_entries()[0]}
        for run in RUNS:
            print(f"{run.name}: {describe(run, entries)}\n    roadside bench {' '.join(run.argv)}")
        return 0
    try:
        run = by_name(args.name)
    except KeyError as exc:
        print(exc.args[0], file=sys.stderr)
        return 2
    from roadside.cli import main as roadside

    return roadside(["bench", *run.argv, *extra])


if __name__ == "__main__":
    sys.exit(main())
