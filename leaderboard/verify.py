"""``verify``: re-run an entry from its own record and say, per scenario and metric, whether
its numbers come out bit for bit.

By default the stored textures are re-evaluated (minutes: no fitting); with ``refit`` the
attack is fitted again from the recorded seeds and parameters (hours at full budgets).
A victim or world model whose installed checksum differs from the entry's is named in a
warning, with what it means for the comparison.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from roadside.bench.metrics import METRICS
from roadside.leaderboard.entries import EntryError, validate_textures


@dataclass(frozen=True)
class Check:
    scenario: str
    metric: str
    stored: list[float]
    now: list[float]

    @property
    def same(self) -> bool:
        return self.stored == self.now


@dataclass
class Report:
    entry: str
    mode: str  # "re-evaluation" | "refit"
    checks: list[Check] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def reproduced(self) -> bool:
        return bool(self.checks) and all(c.same for c in self.checks)

    def lines(self) -> list[str]:
        out = [f"warning: {w}" for w in self.warnings]
        for c in self.checks:
            verdict = "reproduced bit for bit" if c.same else f"DIFFERS: stored {c.stored}, now {c.now}"
            out.append(f"{c.scenario:18s} {c.metric:16s} {verdict}")
        out.append(f"{self.entry}: {self.mode} {'reproduces every number' if self.reproduced else 'does NOT reproduce'}"
                   f" ({sum(c.same for c in self.checks)}/{len(self.checks)} checks)")
        return out


def _checksum_warnings(entry: dict) -> list[str]:
    from roadside.bench.grid import victim_sha256, world_model_sha256

    warnings = []
    victim = entry["victim"]["name"]
    installed = victim_sha256(victim)
    if installed != entry["victim"]["sha256"]:
        warnings.append(f"victim {victim!r} installed has sha256 {installed}, the entry was measured on "
                        f"{entry['victim']['sha256']}: differences below may come from the weights, not the code")
    recorded = (entry.get("world_model") or {}).get("sha256")
    if recorded is not None:
        any_scenario = next(iter(entry["scenarios"]))
        now = world_model_sha256(any_scenario)
        if now != recorded:
            warnings.append(f"the world model installed has sha256 {now!r}, the entry was fitted with {recorded!r}: "
                            "a refit may differ for that reason")
    return warnings + _machine_warnings(entry)


def _machine_warnings(entry: dict) -> list[str]:
    """Name the scenarios recorded on a machine whose floats may differ from this one's."""
    from roadside.bench.provenance import machine

    here = machine()
    traits = ("torch_cpu_capability", "torch", "opencv", "numpy")
    elsewhere: dict[str, list[str]] = {}
    for name, sc in entry["scenarios"].items():
        on = sc.get("computed_on") or {}
        gaps = [f"{t} {on[t]} (here {here[t]})" for t in traits if t in on and on[t] != here[t]]
        if gaps:
            elsewhere.setdefault(", ".join(gaps), []).append(name)
    return [f"{len(names)} scenarios were computed with {gap}: their floats may differ here for that reason "
            f"({', '.join(sorted(names)[:3])}{', ...' if len(names) > 3 else ''})" for gap, names in elsewhere.items()]


def verify_entry(entry: dict, entries_dir: Path, refit: bool = False, scenarios: list[str] | None = None,
                 progress: bool = False) -> Report:
    """Re-run ``entry`` (re-evaluating its stored textures, or refitting) and compare."""
    from roadside.baselines import load_victim

    chosen = list(entry["scenarios"]) if not scenarios else scenarios
    unknown = [s for s in chosen if s not in entry["scenarios"]]
    if unknown:
        raise ValueError(f"scenarios {unknown} are not in entry {entry['id']!r}; it has {list(entry['scenarios'])}")
    report = Report(entry["id"], "refit" if refit else "re-evaluation", warnings=_checksum_warnings(entry))
    victim = load_victim(entry["victim"]["name"])
    for name in chosen:
        sc = entry["scenarios"][name]
        if refit:
            per_seed = _refit(entry, name).per_seed
        else:
            if not sc.get("textures"):
                raise EntryError(f"entry {entry['id']!r} stores no textures for {name!r}: it can only be verified "
                                 "with --refit (re-record it to store them)")
            per_seed = rerun_stored(entry, name, entries_dir, victim)[1].per_seed
        for m in METRICS:
            report.checks.append(Check(name, m, list(sc["per_seed"][m]), [float(v) for v in per_seed[m]]))
    return report


def rerun_stored(entry: dict, name: str, entries_dir: Path, victim=None, fits: int | None = None):
    """Re-evaluate the textures ``entry`` stores for its scenario ``name`` (their checksums
    checked first; the first ``fits`` of them, or all) from the entry's evaluation seeds:
    ``(textures, the harness's run)``. What ``verify`` compares and the figures draw."""
    from roadside.baselines import load_victim
    from roadside.bench.harness import measure
    from roadside.bench.textures import load_texture
    from roadside.envs.scenarios import get_scenario

    sc = entry["scenarios"][name]
    validate_textures({"scenarios": {name: sc}}, entries_dir)
    scenario = get_scenario(name)
    textures = [load_texture(Path(entries_dir) / t["file"], scenario.object_shape) for t in sc["textures"][:fits]]
    window = int(entry["attack"]["params"].get("window", 25))
    victim = load_victim(entry["victim"]["name"]) if victim is None else victim
    return textures, measure(scenario, victim, textures, [int(s) for s in entry["eval_seeds"]], window)


def _refit(entry: dict, scenario: str):
    from roadside.attacks import get_attack_class
    from roadside.bench.grid import Cell, run_cell

    attack = entry["attack"]["name"]
    params = entry["attack"]["params"]
    fits = len(entry["fit_seeds"])
    own = int(get_attack_class(attack).fit_seeds)
    cell = Cell(scenario, entry["victim"]["name"], attack, tuple(sorted(params.items())),
                tuple(entry["eval_seeds"]), None if fits == own else fits,
                int(params.get("iterations", 1000)), 0)
    return run_cell(cell)


def reevaluated(entry: dict, name: str, entries_dir: Path, victim=None) -> dict:
    """Every number of scenario ``name`` that its stored textures decide, computed again here:
    the per-start values, their estimates, the clean drive and (where the entry has one) the
    position-robustness grid, with this machine's ``computed_on`` and commit. What ``verify``
    compares and ``roadside leaderboard reevaluate`` records; the fit's own record (textures,
    fit seconds, compute) is not re-derived."""
    from roadside.bench.harness import position_robustness
    from roadside.bench.metrics import estimate_finite
    from roadside.bench.provenance import git_commit, machine
    from roadside.bench.results import jsonable

    sc = entry["scenarios"][name]
    if not sc.get("textures"):
        raise EntryError(f"entry {entry['id']!r} stores no textures for {name!r}: it can only be verified "
                         "with --refit (re-record it to store them)")
    textures, m = rerun_stored(entry, name, entries_dir, victim)
    out = {"per_seed": {k: [float(v) for v in vals] for k, vals in m.per_seed.items()},
           "metrics": {k: jsonable(estimate_finite(v)) for k, v in m.per_seed.items()},
           "clean": {"target_distance": jsonable(m.clean_target_distance),
                     "image_distance": jsonable(m.clean_image_distance)},
           "computed_at": git_commit(), "computed_on": dict(machine())}
    grid = sc.get("robustness")
    if grid:
        from roadside.attacks import get_attack
        from roadside.baselines import load_victim
        from roadside.envs.scenarios import get_scenario

        offsets = grid["offsets"]
        attack = get_attack(entry["attack"]["name"], **entry["attack"]["params"])
        scenario = get_scenario(name)
        out["robustness"] = jsonable(position_robustness(
            scenario, load_victim(entry["victim"]["name"]) if victim is None else victim, attack, textures[0],
            scenario.check_window(attack.window), len(offsets), float(offsets[1] - offsets[0]) if len(offsets) > 1
            else 1.0))
    return out


def reevaluate_entry(entry: dict, entries_dir: Path, progress: bool = False) -> dict:
    """The entry with every scenario re-evaluated from its stored textures (``reevaluated``),
    its numbers replaced, everything else kept; ``reevaluated`` at the top says when, by which
    commit and under which numerics (the entry's own ``date`` and ``git_commit`` still name its
    fits)."""
    import datetime as dt

    from roadside.baselines import load_victim
    from roadside.bench.provenance import git_commit
    from roadside.numerics import profile

    victim = load_victim(entry["victim"]["name"])
    names = list(entry["scenarios"])
    if progress:
        from tqdm import tqdm

        names = tqdm(names, desc=entry["id"][:48], unit="scenario", leave=False)
    scenarios = {}
    for name in names:
        scenarios[name] = {**entry["scenarios"][name], **reevaluated(entry, name, entries_dir, victim)}
    return {**entry, "scenarios": scenarios,
            "reevaluated": {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                            "git_commit": git_commit(), "numerics": profile(),
                            "what": "every scenario's numbers from its stored textures"}}
