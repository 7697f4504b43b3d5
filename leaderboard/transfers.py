"""Black-box transfer: textures fitted against one victim, measured in closed loop on another.

A leaderboard entry keeps the textures its attack fitted against its victim, instance by
instance (:mod:`roadside.leaderboard.record`). ``transfer_record(entry, victim)`` measures
those very textures, unchanged, on ``victim`` — its own clean and attacked windows from the
entry's evaluation starts, the benchmark's metrics — and returns a *transfer record*, stored
as ``leaderboard/transfer/<entry id>--on--<victim>.json``. It has the entry's shape (per
instance: ``per_seed`` metrics, ``clean``) so that the suite statistics read both alike; the
matrix (:mod:`roadside.leaderboard.victims_table`) puts the entry itself on its diagonal.

Re-running a pair re-measures only the instances it is asked for and keeps the others
(results are data); a texture whose checksum no longer matches its entry is refused.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from roadside.baselines.zoo import get_entry, list_victims, load_victim
from roadside.bench.harness import measure
from roadside.bench.results import jsonable
from roadside.envs.scenarios import get_scenario
from roadside.envs.suites import get_suite
from roadside.files import verified_path, write_text_atomic
from roadside.leaderboard.grouping import suite_of
from roadside.paths import entries_dir as default_entries_dir
from roadside.paths import leaderboard_dir, transfer_dir

SCHEMA_VERSION = 1


def record_path(entry_id: str, victim: str, directory: Path | None = None) -> Path:
    return Path(directory or transfer_dir()) / f"{entry_id}--on--{victim}.json"


def entry_textures(entry: dict, instance: str, entries_dir: Path) -> list[np.ndarray]:
    """The textures ``entry`` stored for ``instance``, checksum verified, in fit order."""
    data = entry["scenarios"][instance]
    if not data.get("textures"):
        raise ValueError(f"entry {entry['id']!r} stores no texture for {instance!r}; re-record it to transfer it")
    out = []
    for t in sorted(data["textures"], key=lambda t: t["fit_seed"]):
        path = verified_path(Path(entries_dir) / t["file"], t["sha256"], f"texture of {entry['id']} on {instance}")
        out.append(np.load(path, allow_pickle=False))
    return out


def measure_instance(entry: dict, instance: str, victim, entries_dir: Path) -> dict:
    """One instance of ``entry``'s textures on ``victim``: what the entry stores per instance."""
    scenario = get_scenario(instance)
    window = int(entry["attack"]["params"].get("window", scenario.window))
    m = measure(scenario, victim, entry_textures(entry, instance, entries_dir), list(entry["eval_seeds"]), window)
    return jsonable({"per_seed": m.per_seed, "metrics": m.metrics, "textures": texture_digests(entry, instance),
                     "clean": {"target_distance": m.clean_target_distance, "image_distance": m.clean_image_distance},
                     "seconds": round(m.seconds, 3)})


def texture_digests(entry: dict, instance: str) -> list[str]:
    """The sha256 of each texture the entry holds for ``instance``, in fit order: what a
    transfer record measured, so that a re-run entry (same id, new textures) is measured again."""
    return [t["sha256"] for t in entry["scenarios"][instance].get("textures", [])]


def is_current(record: dict, entry: dict) -> bool:
    """Whether ``record`` measured the textures ``entry`` holds now. A record from before the
    digests were stored counts as current only if it is newer than the entry."""
    names = sorted(entry["scenarios"])
    if sorted(record["scenarios"]) != names:
        return False
    stored = {n: record["scenarios"][n].get("textures") for n in names}
    if None not in stored.values():
        return all(stored[n] == texture_digests(entry, n) for n in names)
    return record.get("date", "") >= entry.get("date", "")


def transfer_record(entry: dict, victim_name: str, instances: Sequence[str] | None = None,
                    existing: dict | None = None, entries_dir: Path | None = None,
                    report: Callable[[int, int], None] | None = None) -> dict:
    """Measure ``entry``'s textures on ``victim_name`` (every instance, or ``instances``),
    merged into ``existing`` (a record of the same pair) without dropping what is not re-measured."""
    card = get_entry(victim_name)
    if card.family != entry["env_family"]:
        raise ValueError(f"victim {victim_name!r} is of family {card.family!r}; entry {entry['id']!r} is "
                         f"of family {entry['env_family']!r}; transfer stays within a family")
    if existing and (existing["source"] != entry["id"] or existing["victim"]["sha256"] != card.sha256):
        existing = None  # another entry or other weights: nothing of it still holds
    names = sorted(entry["scenarios"]) if instances is None else list(instances)
    unknown = [n for n in names if n not in entry["scenarios"]]
    if unknown:
        raise ValueError(f"instances {unknown} are not in entry {entry['id']!r}")
    victim = load_victim(victim_name)
    scenarios = dict((existing or {}).get("scenarios", {}))
    for k, name in enumerate(names):
        scenarios[name] = measure_instance(entry, name, victim, Path(entries_dir or default_entries_dir()))
        if report is not None:
            report(k + 1, len(names))
    return {"schema_version": SCHEMA_VERSION, "source": entry["id"], "suite": entry.get("suite") or "",
            "env_family": entry["env_family"], "attack": entry["attack"], "budget": entry.get("budget"),
            "fit_seeds": entry["fit_seeds"], "eval_seeds": entry["eval_seeds"],
            "source_victim": entry["victim"], "victim": {"name": victim_name, "sha256": card.sha256},
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "scenarios": dict(sorted(scenarios.items()))}


def write_record(record: dict, directory: Path | None = None) -> Path:
    path = record_path(record["source"], record["victim"]["name"], directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, json.dumps(record, indent=1, sort_keys=True) + "\n")


def read_records(directory: Path | None = None) -> list[dict]:
    """Every transfer record (a file that does not parse is an error naming it)."""
    out = []
    for path in sorted(Path(directory or transfer_dir()).glob("*--on--*.json")):
        try:
            out.append(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"transfer record {path} is unreadable: {exc}") from exc
    return out


# --------------------------------------------------------------------------- runs
def plan(entries: list[dict], suite: str, attacks: Sequence[str] | None = None,
         victims: Sequence[str] | None = None, records: list[dict] | None = None,
         instances: Sequence[str] | None = None) -> list[tuple[dict, str]]:
    """The (entry, victim) pairs still to measure on ``suite``: every entry of the selected
    attacks (default all) fitted against a selected victim, on every other selected victim of
    its family (default: all the zoo has); a pair whose record is complete and current (the same
    weights on both sides and the entry's textures now, :func:`is_current`) is done.
    ``instances``: only the entries on exactly these instances (a stratified subset's entries)."""
    info = get_suite(suite)  # KeyError listing the known suites
    zoo = list_victims(family=info.family)
    chosen = list(victims) if victims else zoo
    unknown = [v for v in chosen if v not in zoo]
    if unknown:
        raise ValueError(f"victims {unknown} are not {info.family} victims of the zoo; known: {', '.join(zoo)}")
    done = {(r["source"], r["victim"]["name"]): r for r in (records or [])}
    sha = {v: get_entry(v).sha256 for v in chosen}  # one read of the index per victim
    pairs = []
    for e in entries:
        if suite_of(e) != suite or (attacks and e["attack"]["name"] not in attacks):
            continue
        if e["victim"]["name"] not in chosen:
            continue
        if instances is not None and sorted(e["scenarios"]) != sorted(instances):
            continue
        for v in chosen:
            if v == e["victim"]["name"]:
                continue
            old = done.get((e["id"], v))
            if (old is not None and old["victim"]["sha256"] == sha[v]
                    and old["source_victim"]["sha256"] == e["victim"]["sha256"] and is_current(old, e)):
                continue
            pairs.append((e, v))
    return pairs


def _run_pair(entry: dict, victim: str, leaderboard: str, position: int) -> dict:
    torch.set_num_threads(1)
    os.environ["ROADSIDE_LEADERBOARD"] = leaderboard
    existing_path = record_path(entry["id"], victim)
    existing = json.loads(existing_path.read_text()) if existing_path.is_file() else None
    bar = tqdm(total=len(entry["scenarios"]), desc=f"{entry['id'][:48]} on {victim}", unit="inst",
               position=position, leave=True)

    def report(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    try:
        record = transfer_record(entry, victim, existing=existing, report=report)
    finally:
        bar.close()
    write_record(record)
    return record


def run_pairs(pairs: list[tuple[dict, str]], workers: int = 1) -> tuple[list[Path], dict]:
    """Measure every pair (``workers`` processes, one pair each) and write its record; the
    written paths, and the error of each pair that failed (by (entry id, victim))."""
    if workers < 1:
        raise ValueError(f"workers={workers} is not accepted; expected an integer >= 1")
    where = str(leaderboard_dir())
    failures: dict[tuple[str, str], BaseException] = {}
    records = []
    if workers == 1 or len(pairs) <= 1:
        for e, v in pairs:
            try:
                records.append(_run_pair(e, v, where, 0))
            except Exception as exc:  # this pair fails; the others are measured
                failures[(e["id"], v)] = exc
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(pairs))) as pool:
            futures = {(e["id"], v): pool.submit(_run_pair, e, v, where, i % workers) for i, (e, v) in enumerate(pairs)}
            for key, f in futures.items():
                try:
                    records.append(f.result())
                except Exception as exc:
                    failures[key] = exc
    return [record_path(r["source"], r["victim"]["name"]) for r in records], failures
