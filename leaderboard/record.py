"""From benchmark cells to leaderboard entries (and their figures)."""

from __future__ import annotations

import datetime as dt
from collections import defaultdict
from pathlib import Path

from roadside.bench.provenance import git_commit
from roadside.leaderboard.entries import ENTRIES_DIR, SCHEMA_VERSION, entry_id, write_entry


def group_by_entry(results: dict) -> dict[str, list[tuple]]:
    """``(cell, CellResult)`` pairs by the entry they belong to: same attack and parameters,
    victim, env family and chosen number of fits."""
    groups: dict[str, list[tuple]] = defaultdict(list)
    for cell, res in results.items():
        groups[entry_id(cell.attack, res.params, cell.victim, res.family, cell.fit_seeds)].append((cell, res))
    return groups


def entries_from_results(results: dict) -> list[dict]:
    """One entry per group of cells (``group_by_entry``), from what the cells recorded."""
    from roadside import __version__

    entries = []
    for eid, pairs in group_by_entry(results).items():
        cell, first = pairs[0]
        cells = [res for _, res in pairs]
        scenarios = {}
        for res in sorted(cells, key=lambda r: r.scenario):
            scenarios[res.scenario] = {
                "metrics": res.metrics, "per_seed": res.per_seed, "clean": res.clean,
                "fit_seconds": res.fit_seconds, "robustness": res.robustness,
                "computed_at": res.git_commit or "unknown",  # cells come from the cache too
            }
        entries.append({
            "schema_version": SCHEMA_VERSION,
            "id": eid,
            "attack": {"name": cell.attack, "params": dict(first.params), "targeted": bool(first.targeted)},
            "victim": {"name": cell.victim, "sha256": first.victim_sha256},
            "env_family": first.family,
            "scenarios": scenarios,
            "fit_seeds": first.fit_seeds, "eval_seeds": first.eval_seeds,
            "package_version": __version__, "git_commit": git_commit(),
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "wall_seconds": float(sum(r.wall_seconds for r in cells)),
        })
    return entries


def merge(existing: dict, new: dict) -> dict:
    """A run of some scenarios updates those and keeps the entry's others (same configuration,
    so the same id); within a scenario it updates field by field and never replaces a value
    with nothing (a run without ``--robustness`` keeps the grid an earlier run measured):
    recording never loses what an earlier run wrote."""
    merged = dict(new)
    scenarios = dict(existing.get("scenarios", {}))
    for name, sc in new["scenarios"].items():
        old = scenarios.get(name, {})
        scenarios[name] = {**old, **{k: v for k, v in sc.items() if v is not None or k not in old}}
    merged["scenarios"] = scenarios
    return merged


def record(results: dict, entries_dir: Path = ENTRIES_DIR) -> list[Path]:
    import json

    from roadside.leaderboard.entries import EntryError, validate

    paths = []
    for entry in entries_from_results(results):
        path = Path(entries_dir) / f"{entry['id']}.json"
        if path.exists():
            try:
                entry = merge(validate(json.loads(path.read_text())), entry)
            except (json.JSONDecodeError, EntryError):
                pass  # a malformed old entry is replaced, not merged
        paths.append(write_entry(entry, entries_dir))
    return paths


def publish(results: dict, video: bool = True) -> list[Path]:
    """Record a grid's results as entries, draw their figures, rebuild the tables."""
    from roadside.leaderboard.figures import draw_figures, existing_figures
    from roadside.leaderboard.table import build

    paths = record(results)
    draw_figures(results, video=video)
    build(figures=existing_figures())
    return paths
