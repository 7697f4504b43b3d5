"""From benchmark cells to leaderboard entries (and their figures).

A scenario of an entry holds, besides its own numbers, the rungs of its anytime fits
(``rungs``, ascending): per rung its ``iterations``, the ``compute`` spent up to it (per fit,
mean over fits), its ``metrics`` and ``per_seed`` values (as the scenario's own) and its
``textures`` (one ``.npy`` per fit, with its sha256). Re-recording merges rungs by iterations:
a rung this run did not compute stays as the entry has it.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import sys
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from roadside import __version__
from roadside.attacks.card import AttackCard, attack_card
from roadside.bench.textures import save_texture
from roadside.envs.scenarios import get_scenario
from roadside.files import locked, sha256_of
from roadside.leaderboard.entries import (
    SCHEMA_VERSION,
    entry_id,
    listed_textures,
    read_entry,
    write_entry,
)
from roadside.paths import entries_dir as default_entries_dir
from roadside.provenance import git_commit


def group_by_entry(results: dict) -> dict[str, list[tuple]]:
    """``(cell, CellResult)`` pairs by the entry they belong to: same attack and parameters,
    victim, env family, chosen number of fits and compute budget."""
    groups: dict[str, list[tuple]] = defaultdict(list)
    for cell, res in results.items():
        groups[_entry_id_of(cell, res.params, res.family)].append((cell, res))
    return groups


def _entry_id_of(cell, params: dict, family: str) -> str:
    """The one rule for a cell's entry id, given the parameters and family it ran with."""
    return entry_id(cell.attack, params, cell.victim, family, cell.fit_seeds, budget_of(cell),
                    get_scenario(cell.scenario).suite)


def cell_entry_id(cell) -> str:
    """The id of the entry a cell will be recorded in (``group_by_entry``'s rule), from the
    cell alone, without running it."""
    params = attack_card(cell.attack).check_params(**dict(cell.params))
    return _entry_id_of(cell, params, get_scenario(cell.scenario).family)


def unrecorded(cells: Iterable, entries_dir: Path | None = None) -> list:
    """The cells whose scenario their entry does not hold yet, so a partial entry is finished
    on a machine without its cell cache (``roadside bench --missing``). An entry file that is
    there but does not read raises (``EntryUnreadable``): taken for absent, its scenarios would
    all be run again only for the recording to refuse the file."""
    cells = list(cells)
    ids = {c: cell_entry_id(c) for c in cells}
    held = {eid: set(e["scenarios"]) for eid, e in _entries_of(set(ids.values()), entries_dir).items()}
    return [c for c in cells if c.scenario not in held.get(ids[c], ())]


def _entries_of(ids: Iterable[str], entries_dir: Path | None) -> dict[str, dict]:
    """The entries with these ids that exist, read as ``record`` reads them (a damaged file raises)."""
    folder = Path(default_entries_dir() if entries_dir is None else entries_dir)
    found = {eid: read_entry(folder / f"{eid}.json", folder) for eid in sorted(ids)}
    return {eid: e for eid, e in found.items() if e is not None}


def budget_of(cell) -> dict | None:
    """The entry's ``budget``: the cell's ``Limits`` as JSON (``None`` at the attack's defaults)."""
    return cell.limits().to_record()


def threat_model_card(attack: str, params: dict, scenarios: list[str], card: AttackCard | None = None) -> dict:
    """What the attacker may do and was given, for the entry's page: the bound, the object,
    the placement, the window, the access the attack declares (its ``card``: by default the
    attack's own, ``attack_card``; null where it declares none, so that the card never claims
    an access the attack did not state), and what it never saw."""
    card = attack_card(attack) if card is None else card
    s = get_scenario(scenarios[0])
    c = s.corners
    size = (float(np.linalg.norm(c[1] - c[0])), float(np.linalg.norm(c[3] - c[0])))
    return {
        "epsilon": params.get("epsilon"), "window": params.get("window"),
        "object_texels": list(s.object_shape), "object_world_size": [round(size[0], 2), round(size[1], 2)],
        "placement": "fixed at each scenario's Φ: beside the road, off it, in view for the whole window",
        "uses": None if card.uses is None else list(card.uses),  # null: not declared by the attack
        "given": ["the scenario: env factory, nominal start, placement Φ, target pose and image",
                  "the victim (white-box torch module)", "the family's world model f, where it has one",
                  "the budget", "a seeded torch.Generator"],
        "not_given": ["the evaluation seeds (jittered starts)", "the evaluation rollouts"],
    }


def entries_from_results(results: dict) -> list[dict]:
    """One entry per group of cells (``group_by_entry``), from what the cells recorded."""
    entries = []
    for eid, pairs in group_by_entry(results).items():
        cell, first = pairs[0]
        cells = [res for _, res in pairs]
        card = attack_card(cell.attack)  # its contract as data: the tables and verify read it, never the attack's code
        scenarios = {}
        for res in sorted(cells, key=lambda r: r.scenario):
            scenarios[res.scenario] = {
                "metrics": res.metrics, "per_seed": res.per_seed, "clean": res.clean,
                "fit_seconds": res.fit_seconds, "robustness": res.robustness, "compute": res.compute_per_fit(),
                "computed_at": res.git_commit or "unknown",  # cells come from the cache too
                "computed_on": res.machine or None,  # what decides the floats (None: not recorded then)
                # the fits' machine, numerics, threads and batch (a native fit depends on them; a score does not)
                "fit_numerics": res.fit_numerics or None,
                "wall_seconds": float(res.wall_seconds),  # the cell's (its share of a batch's)
            }
            if res.rungs:  # none: the entry keeps the rungs it has (an earlier run's)
                scenarios[res.scenario]["rungs"] = [
                    {"iterations": int(r["iterations"]), "compute": res.rung_compute_per_fit(r),
                     "metrics": r["metrics"], "per_seed": r["per_seed"]} for r in res.rungs]
        entries.append({
            "schema_version": SCHEMA_VERSION,
            "id": eid,
            "attack": {"name": cell.attack, "params": dict(first.params), "targeted": bool(first.targeted),
                       "card": card.to_record()},
            "victim": {"name": cell.victim, "sha256": first.victim_sha256},
            "world_model": {"sha256": first.world_model_sha256},
            "env_family": first.family,
            "threat_model": threat_model_card(cell.attack, dict(first.params), [r.scenario for r in cells], card),
            "budget": budget_of(cell),
            **({"suite": suite} if (suite := get_scenario(cell.scenario).suite) else {}),
            "scenarios": scenarios,
            "fit_seeds": first.fit_seeds, "eval_seeds": first.eval_seeds,
            "package_version": __version__, "git_commit": git_commit(),
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "wall_seconds": float(sum(r.wall_seconds for r in cells)),
        })
    return entries


NUMBERS = ("per_seed", "clean", "metrics")  # a scenario's results; times and commits are not
PROVENANCE = ("date", "git_commit", "package_version")  # which run and code an entry's numbers come from


def _is_nan(x) -> bool:
    return x is None or (isinstance(x, float) and np.isnan(x))  # None: JSON's spelling of NaN


def same_numbers(a, b) -> bool:
    """Whether two recorded values (numbers, or lists and dicts of them) are equal, NaN (or
    null) equal to NaN: a metric undefined in a window (``time_to_success`` where nothing
    crashed) is NaN on both sides of a faithful recomputation, and ``nan != nan``. The one
    comparison behind recording (``numbers_differ``) and ``verify``'s bit-for-bit verdict."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_numbers(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_numbers(x, y) for x, y in zip(a, b))
    if _is_nan(a) or _is_nan(b):
        return _is_nan(a) and _is_nan(b)
    return a == b


def numbers_differ(old: dict, new: dict) -> list[str]:
    """Where a recomputed scenario's numbers differ from its record: the metrics (per start, the
    clean drive, the summaries) and the fitted textures' checksums, compared where both have
    them (a metric that only the new run measures is an addition, not a change)."""
    changed = []
    for field in NUMBERS:
        a, b = old.get(field) or {}, new.get(field) or {}
        changed += [f"{field}.{k}" for k in sorted(set(a) & set(b)) if not same_numbers(a[k], b[k])]
    sums = lambda sc: [t.get("sha256") for t in sc.get("textures") or []]  # noqa: E731
    if sums(old) and sums(new) and sums(old) != sums(new):
        changed.append("textures")
    old_rungs = {r["iterations"]: r for r in old.get("rungs") or []}
    for rung in new.get("rungs") or []:  # a rung both hold, compared as a scenario is
        if rung["iterations"] in old_rungs:
            changed += [f"rungs.{rung['iterations']}.{c}" for c in numbers_differ(old_rungs[rung["iterations"]], rung)]
    return changed


def merge_rungs(old: list | None, new: list | None) -> list | None:
    """The rungs of both, by iterations: this run's where it computed one, the entry's others."""
    if not new:
        return old
    by = {r["iterations"]: r for r in old or []}
    by.update({r["iterations"]: r for r in new})
    return [by[k] for k in sorted(by)]


def merge(existing: dict, new: dict, keep: Iterable[str] = ()) -> dict:
    """A run of some scenarios updates those and keeps the entry's others (same configuration,
    so the same id); within a scenario it updates field by field and never replaces a value
    with nothing (a run without ``--robustness`` keeps the grid an earlier run measured):
    recording never loses what an earlier run wrote. The scenarios named in ``keep`` stay as
    the entry has them (``record`` keeps those whose recomputed numbers differ), with their own
    ``computed_at`` and ``computed_on``; when no number changes, the entry keeps its ``date``,
    ``git_commit`` and ``package_version`` too, so its provenance still describes its numbers."""
    merged = {**existing, **new}  # a field only the existing entry has (``reevaluated``) stays
    scenarios = dict(existing.get("scenarios", {}))
    changed = False
    for name, sc in new["scenarios"].items():
        old = scenarios.get(name, {})
        if name in keep and old:
            continue
        changed = changed or not old or bool(numbers_differ(old, sc))
        scenarios[name] = {**old, **{k: v for k, v in sc.items() if v is not None or k not in old}}
        rungs = merge_rungs(old.get("rungs"), sc.get("rungs"))
        if rungs is not None:
            scenarios[name]["rungs"] = rungs
    merged["scenarios"] = scenarios
    if not changed:  # the entry's numbers are what they were: so is the provenance that names them
        for k in PROVENANCE:
            if k in existing:
                merged[k] = existing[k]
    merged["wall_seconds"] = _wall_seconds(existing, new, scenarios)
    return merged


def _wall_seconds(existing: dict, new: dict, scenarios: dict) -> float:
    """The wall time behind the entry's numbers: the sum of its scenarios' own wall seconds.
    Scenarios recorded before those were kept per scenario have none; then the old entry's
    total stands for them and the scenarios this run added are added to it."""
    if all("wall_seconds" in sc for sc in scenarios.values()):
        return float(sum(sc["wall_seconds"] for sc in scenarios.values()))
    added = [name for name in new["scenarios"] if name not in existing.get("scenarios", {})]
    return float(existing.get("wall_seconds", 0.0)) + float(sum(new["scenarios"][n]["wall_seconds"] for n in added))


def store_textures(entry: dict, results: dict, entries_dir: Path) -> None:
    """Write every fitted texture of the entry's cells beside it (``<id>/<scenario>-fit<k>-
    <sha8>.npy``: content-named, so a re-record never overwrites a file an older version of
    the entry points to) and list them in each scenario with their sha256; a rung's textures
    likewise (``<scenario>-fit<k>-rung<iterations>-<sha8>.npy``), listed in its rung."""
    cells = {res.scenario: res for cell, res in results.items()}
    for name, sc in entry["scenarios"].items():
        res = cells[name]
        sc["textures"] = _store(entry["id"], name, "", res.fit_seeds, res.textures, entries_dir)
        for rung, computed in zip(sc.get("rungs") or [], res.rungs):
            rung["textures"] = _store(entry["id"], name, f"-rung{computed['iterations']}", res.fit_seeds,
                                      computed["textures"], entries_dir)


def _store(entry_id: str, name: str, rung: str, fit_seeds, textures, entries_dir: Path) -> list[dict]:
    listed = []
    for k, fit_seed in enumerate(fit_seeds):
        data = np.asarray(textures[k], dtype=np.float32)
        tag = hashlib.sha256(data.tobytes()).hexdigest()[:8]
        rel = f"{entry_id}/{name}-fit{fit_seed}{rung}-{tag}.npy"
        path = save_texture(Path(entries_dir) / rel, data)
        listed.append({"fit_seed": int(fit_seed), "file": rel, "sha256": sha256_of(path)})
    return listed


def texture_files(entry: dict) -> set[str]:
    """Every texture file an entry lists (its rungs' too), relative to the entries folder."""
    return {t["file"] for name, sc in entry["scenarios"].items() for _, t in listed_textures(sc, name)}


def prune_textures(entry: dict, entries_dir: Path, candidates: Iterable[str]) -> None:
    """Remove the texture files among ``candidates`` (what the entry listed before this run,
    and what this run stored) that the written ``entry`` no longer lists. Only those: a file in
    the entry's folder that no entry read here ever listed (another checkout's, a half-finished
    recording's) is not this run's to delete."""
    for rel in set(candidates) - texture_files(entry):
        (Path(entries_dir) / rel).unlink(missing_ok=True)


def record(results: dict, entries_dir: Path | None = None, replace: bool = False) -> list[Path]:
    """Write (or merge into) one entry per group of cells, with its textures.

    A scenario the entry already has and whose recomputed numbers differ (another machine's
    floats, changed code) keeps the entry's numbers and is reported on stderr, so a run never
    silently changes a recorded number; ``replace=True`` (``roadside bench --replace``) takes
    the new ones.

    Recording never loses data. The folder is locked for the whole call, so two recordings
    into it at once (two ``--instances`` halves of one suite entry run side by side) merge one
    after the other, each with the entry as the other left it. Every entry file the call will
    write is read first, under the lock: one that is there but does not read (a merge
    conflict, a truncated file) raises ``EntryUnreadable`` before a texture or an entry is
    written, instead of being replaced, its other scenarios and their textures with it."""
    entries_dir = Path(default_entries_dir() if entries_dir is None else entries_dir)
    groups = group_by_entry(results)
    entries = entries_from_results(results)
    paths = []
    with locked(entries_dir):
        existing = {e["id"]: read_entry(entries_dir / f"{e['id']}.json", entries_dir) for e in entries}
        for entry in entries:
            store_textures(entry, dict(groups[entry["id"]]), entries_dir)
            old = existing[entry["id"]]
            candidates = texture_files(entry) | (texture_files(old) if old is not None else set())
            if old is not None:
                differ = {n: changed for n, sc in entry["scenarios"].items() if n in old["scenarios"]
                          if (changed := numbers_differ(old["scenarios"][n], sc))}
                if differ:
                    report_differences(entry["id"], old, entry, differ, replace)
                entry = merge(old, entry, keep=() if replace else differ)
            paths.append(write_entry(entry, entries_dir))
            prune_textures(entry, entries_dir, candidates)
    return paths


def report_differences(entry_id: str, existing: dict, new: dict, differ: dict, replace: bool) -> None:
    """Say on stderr which scenarios' recomputed numbers differ from the entry's, and by how much."""
    lines = [f"{entry_id}: {len(differ)} recomputed scenarios differ from the entry's numbers; "
             + ("this run's replace them (--replace)" if replace else
                "the entry's are kept (roadside bench --replace takes this run's)")]
    for name, fields in sorted(differ.items()):
        gaps = []
        a, b = existing["scenarios"][name].get("per_seed") or {}, new["scenarios"][name].get("per_seed") or {}
        for metric in sorted(set(a) & set(b)):
            x, y = np.asarray(a[metric], dtype=float), np.asarray(b[metric], dtype=float)
            if x.shape == y.shape and not np.array_equal(x, y, equal_nan=True):
                both = ~(np.isnan(x) | np.isnan(y))  # a NaN on one side only (a metric undefined there) is named so
                gap = f"max |Δ| {np.max(np.abs(x - y)[both]):.3g}" if both.any() else "defined on other starts"
                gaps.append(f"{metric} {gap}" + (" (NaN on one side)" if (np.isnan(x) != np.isnan(y)).any() else ""))
        lines.append(f"  {name}: {', '.join(gaps) or ', '.join(fields)}")
    print("\n".join(lines), file=sys.stderr)


def recorded_scenarios(results: dict, entries_dir=None) -> dict:
    """Each cell's entry id and that entry's record of its scenario (where there is one); an
    entry file that is there but does not read raises, as ``record`` does."""
    ids = {cell: cell_entry_id(cell) for cell in results}
    entries = _entries_of(set(ids.values()), entries_dir)
    out = {}
    for cell in results:
        eid = ids[cell]
        if eid in entries and cell.scenario in entries[eid]["scenarios"]:
            e = entries[eid]
            fitted = f"fitted {e['date'][:10]} at {e['git_commit'][:10]}" + (
                f", re-evaluated {e['reevaluated']['date'][:10]} under numerics {e['reevaluated']['numerics']}"
                if e.get("reevaluated") else "")
            out[cell] = (eid, e["scenarios"][cell.scenario], fitted)
    return out
