"""The benchmark itself: the grid of scenarios × victims × registered attacks.

``pytest bench/ --benchmark`` runs it at full budgets (1000 iterations, 5 evaluation seeds),
writes the leaderboard entries to ``leaderboard/entries/`` and rebuilds the tables. Without
the flag the same grid runs with tiny budgets into a temporary folder (CI's smoke test).
The suite here is the front door, so it — unlike the ``roadside.bench`` library — calls
into ``roadside.leaderboard`` to record what it measured.
"""

from __future__ import annotations

import json
import pytest

from roadside.leaderboard.entries import read_entries


@pytest.fixture(scope="session")
def selection(request, full):
    opt = request.config.getoption
    from roadside.bench.selection import Selection

    return Selection(
        scenarios=opt("--bench-scenarios") or (None if full else ["straight"]),
        attacks=opt("--bench-attacks"), victims=opt("--bench-victims"),
        seeds=opt("--bench-seeds") or (5 if full else 2),
        iterations=opt("--bench-iterations") or (1000 if full else 2),
        robustness=7 if full else 0, params=tuple(opt("--bench-param") or ()),
    )


def test_grid(selection, full, tmp_path_factory, capsys, request):
    from roadside.bench.grid import CACHE_DIR, run_grid
    from roadside.bench.selection import select_cells
    from roadside.bench.thesis import thesis_table
    from roadside.leaderboard.record import recorded_scenarios
    from roadside.leaderboard.record import record
    from roadside.paths import entries_dir, leaderboard_dir
    from roadside.leaderboard.build import build

    cells = select_cells(selection)
    if not full:  # the smoke run: random averaged over 2 draws, not 10
        import dataclasses

        cells = [dataclasses.replace(c, fit_seeds=2 if c.attack == "random" else 1) for c in cells]
    cache = CACHE_DIR if full else tmp_path_factory.mktemp("cells")
    entries_dir = entries_dir() if full else tmp_path_factory.mktemp("entries")
    out_dir = leaderboard_dir() if full else tmp_path_factory.mktemp("tables")
    outcome = run_grid(cells, workers=1 if not full else request.config.getoption("--bench-workers"), cache_dir=cache, progress=full)
    assert not outcome.failures, outcome.failures
    paths = record(outcome.results, entries_dir)
    df, skipped = build(entries_dir, out_dir)
    assert not skipped
    entries, _ = read_entries(entries_dir)
    recorded = {json.loads(p.read_text())["id"] for p in paths}
    assert {e["attack"]["name"] for e in entries if e["id"] in recorded} == {c.attack for c in cells}
    assert recorded <= set(df["id"])  # the table holds this run's entries (and, at full size, earlier ones)
    if not full:  # computed now, not cached: each scenario names this checkout's commit
        from roadside.provenance import git_commit

        assert {sc["computed_at"] for e in entries if e["id"] in recorded for sc in e["scenarios"].values()} == {git_commit()}
    for name in ("LEADERBOARD.md", "leaderboard.csv", "index.html"):
        assert (out_dir / name).stat().st_size > 0
    with capsys.disabled():
        print(f"\n{len(cells)} cells in {outcome.seconds:.0f} s ({outcome.cached} cached)")
        print(thesis_table(outcome.results, recorded_scenarios(outcome.results, entries_dir)))
