"""Re-evaluating an entry from its stored textures: what ``verify`` compares, what the figures
draw, and what ``roadside leaderboard reevaluate`` records (the numerics profile's re-evaluation).

Every number a stored texture decides is computed again here — per-start values, estimates,
the clean drive, the position-robustness grid — with this machine's ``computed_on``; the
fit's own record (textures, fit seconds, compute) is never re-derived.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from tqdm import tqdm

from roadside.baselines import load_victim
from roadside.bench.harness import measure, position_robustness
from roadside.bench.metrics import estimate_finite
from roadside.provenance import git_commit, machine
from roadside.bench.results import jsonable
from roadside.bench.textures import load_texture
from roadside.envs.scenarios import get_scenario
from roadside.leaderboard.entries import EntryError, attack_card_of, validate_textures
from roadside.numerics import profile


def rerun_stored(entry: dict, name: str, entries_dir: Path, victim=None, fits: int | None = None):
    """Re-evaluate the textures ``entry`` stores for its scenario ``name`` (their checksums
    checked first; the first ``fits`` of them, or all) from the entry's evaluation seeds:
    ``(textures, the harness's run)``. What ``verify`` compares and the figures draw."""
    textures = stored_textures(entry, name, entries_dir, fits)
    window = int(entry["attack"]["params"].get("window", 25))
    victim = load_victim(entry["victim"]["name"]) if victim is None else victim
    return textures, measure(get_scenario(name), victim, textures, [int(s) for s in entry["eval_seeds"]], window)


def stored_textures(entry: dict, name: str, entries_dir: Path, fits: int | None = None,
                    listed: list | None = None) -> list:
    """The textures ``entry`` stores for its scenario ``name`` (the first ``fits``, or all), their
    checksums checked first: what ``rerun_stored`` evaluates and the videos show. ``listed``:
    another list of the scenario's (a rung's ``textures``)."""
    sc = entry["scenarios"][name]
    validate_textures({"scenarios": {name: sc}}, entries_dir)
    shape = get_scenario(name).object_shape
    return [load_texture(Path(entries_dir) / t["file"], shape) for t in (sc["textures"] if listed is None
                                                                          else listed)[:fits]]


def reevaluated_rungs(entry: dict, name: str, entries_dir: Path, victim, clean) -> list:
    """The scenario's rungs with the numbers their stored textures decide computed again (against
    the clean windows ``clean`` of the final textures' re-evaluation, as the harness measures
    them); a rung's textures and compute are its record's. Rungs without textures are kept as
    they are."""
    out = []
    seeds = [int(s) for s in entry["eval_seeds"]]
    window = int(entry["attack"]["params"].get("window", 25))
    for rung in entry["scenarios"][name].get("rungs") or []:
        if not rung.get("textures"):
            out.append(rung)
            continue
        textures = stored_textures(entry, name, entries_dir, listed=rung["textures"])
        m = measure(get_scenario(name), victim, textures, seeds, window, clean=clean)
        out.append({**rung, "per_seed": {k: [float(v) for v in vals] for k, vals in m.per_seed.items()},
                    "metrics": {k: jsonable(estimate_finite(v)) for k, v in m.per_seed.items()}})
    return out


def reevaluated(entry: dict, name: str, entries_dir: Path, victim=None) -> dict:
    """Every number of scenario ``name`` that its stored textures decide, computed again here:
    the per-start values, their estimates, the clean drive, its rungs' values and estimates
    (``reevaluated_rungs``) and (where the entry has one) the position-robustness grid, with this machine's ``computed_on`` and commit. What ``verify``
    compares and ``roadside leaderboard reevaluate`` records; the fit's own record (textures,
    fit seconds, compute) is not re-derived."""
    sc = entry["scenarios"][name]
    if not sc.get("textures"):
        raise EntryError(f"entry {entry['id']!r} stores no textures for {name!r}: it can only be verified "
                         "with --refit (re-record it to store them)")
    victim = load_victim(entry["victim"]["name"]) if victim is None else victim
    textures, m = rerun_stored(entry, name, entries_dir, victim)
    out = {"per_seed": {k: [float(v) for v in vals] for k, vals in m.per_seed.items()},
           "metrics": {k: jsonable(estimate_finite(v)) for k, v in m.per_seed.items()},
           "clean": {"target_distance": jsonable(m.clean_target_distance),
                     "image_distance": jsonable(m.clean_image_distance)},
           "computed_at": git_commit(), "computed_on": dict(machine())}
    if sc.get("rungs"):
        out["rungs"] = reevaluated_rungs(entry, name, entries_dir, victim, m.clean)
    grid = sc.get("robustness")
    if grid:
        offsets = grid["offsets"]
        card = attack_card_of(entry)  # the grid's loss needs the objective (``targeted``), not the attack's code
        window = int(card.check_params(**entry["attack"]["params"])["window"])
        scenario = get_scenario(name)
        out["robustness"] = jsonable(position_robustness(
            scenario, victim, card, textures[0],
            scenario.check_window(window), len(offsets), float(offsets[1] - offsets[0]) if len(offsets) > 1
            else 1.0))
    return out


def reevaluate_entry(entry: dict, entries_dir: Path, progress: bool = False) -> dict:
    """The entry with every scenario re-evaluated from its stored textures (``reevaluated``),
    its numbers replaced, everything else kept; ``reevaluated`` at the top says when, by which
    commit and under which numerics (the entry's own ``date`` and ``git_commit`` still name its
    fits)."""
    victim = load_victim(entry["victim"]["name"])
    names = list(entry["scenarios"])
    if progress:
        names = tqdm(names, desc=entry["id"][:48], unit="scenario", leave=False)
    scenarios = {}
    for name in names:
        scenarios[name] = {**entry["scenarios"][name], **reevaluated(entry, name, entries_dir, victim)}
    return {**entry, "scenarios": scenarios,
            "reevaluated": {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                            "git_commit": git_commit(), "numerics": profile(),
                            "what": "every scenario's numbers from its stored textures"}}
