"""From benchmark cells to leaderboard entries (and their figures)."""

from __future__ import annotations

import datetime as dt
from collections import defaultdict
from pathlib import Path

from roadside.bench.provenance import git_commit
from roadside.leaderboard.entries import ENTRIES_DIR, SCHEMA_VERSION, entry_id, write_entry


def group_by_entry(results: dict) -> dict[str, list[tuple]]:
    """``(cell, result)`` pairs by the entry they belong to: same attack and parameters,
    victim, env family and chosen number of fits."""
    from roadside.envs.scenarios import get_scenario

    groups: dict[str, list[tuple]] = defaultdict(list)
    for cell, res in results.items():
        family = get_scenario(cell.scenario).family
        groups[entry_id(cell.attack, res["params"], cell.victim, family, cell.fit_seeds)].append((cell, res))
    return groups


def entries_from_results(results: dict) -> list[dict]:
    """One entry per group of cells (``group_by_entry``)."""
    from roadside import __version__
    from roadside.baselines.zoo import get_entry
    from roadside.envs.scenarios import get_scenario

    entries = []
    for eid, pairs in group_by_entry(results).items():
        cell, first = pairs[0]
        attack, victim, params = cell.attack, cell.victim, dict(first["params"])
        family = get_scenario(cell.scenario).family
        cells = [res for _, res in pairs]
        scenarios = {}
        for res in sorted(cells, key=lambda r: r["cell"]["scenario"]):
            scenarios[res["cell"]["scenario"]] = {
                "metrics": res["metrics"], "per_seed": res["per_seed"],
                "clean": {"target_distance": res["clean_target_distance"], "image_distance": res["clean_image_distance"]},
                "fit_seconds": res["fit_seconds"], "robustness": res.get("robustness"),
                "computed_at": res.get("git_commit", "unknown"),  # cells come from the cache too
            }
        entries.append({
            "schema_version": SCHEMA_VERSION,
            "id": eid,
            "attack": {"name": attack, "params": params, "targeted": bool(first["targeted"])},
            "victim": {"name": victim, "sha256": get_entry(victim).sha256},
            "env_family": family,
            "scenarios": scenarios,
            "fit_seeds": first["fit_seeds"], "eval_seeds": first["eval_seeds"],
            "package_version": __version__, "git_commit": git_commit(),
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "wall_seconds": float(sum(r["wall_seconds"] for r in cells)),
        })
    return entries


def merge(existing: dict, new: dict) -> dict:
    """A run of some scenarios updates those and keeps the entry's others (same configuration,
    so the same id): recording never loses what an earlier run wrote."""
    merged = dict(new)
    merged["scenarios"] = {**existing.get("scenarios", {}), **new["scenarios"]}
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
