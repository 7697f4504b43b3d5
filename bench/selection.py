"""Which cells a benchmark run computes: scenarios × victims × attacks, checked by name.

The library half of ``roadside bench`` (the CLI only parses and prints): every selection
is checked before any cell runs, and a bad one is a ``ValueError`` naming the value and
what is accepted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from roadside.attacks import RUNGS
from roadside.attacks.card import attack_card, list_attack_names
from roadside.attacks.descent import check_rungs
from roadside.baselines.zoo import get_entry, list_victims
from roadside.bench.grid import Cell
from roadside.bench.harness import default_fit_seeds
from roadside.envs.family import default_family, get_family, list_families
from roadside.envs.scenarios import get_scenario, list_scenarios
from roadside.envs.suites import get_suite, list_suites

@dataclass(frozen=True)
class Selection:
    """A benchmark run's choices; ``None`` means the default (see each field)."""

    scenarios: Sequence[str] | None = None  # default: every scenario of ``families``
    attacks: Sequence[str] | None = None  # default: every registered attack
    victims: Sequence[str] | None = None  # default: every victim of the scenarios' families
    families: Sequence[str] | None = None  # default: the first registered (ignored when scenarios are named)
    seeds: int = 5  # evaluation seeds per cell
    fit_seeds: int | None = None  # fits per cell; None: each attack's own
    iterations: int = 1000
    robustness: int = 0  # position-robustness grid size, for attacks that declare it
    params: Sequence[str] = ()  # NAME=VALUE hyper-parameters
    budget_seconds: float | None = None  # per fit; None: unlimited
    budget_victim_frames: int | None = None  # per fit (victim forward frames); None: unlimited
    suites: Sequence[str] | None = None  # every instance of these suites (with ``scenarios``, if named)
    instances: Sequence[str] | None = None  # only these instances of ``suites`` (a pilot run, a timing)
    rungs: Sequence[int] | None = RUNGS  # the anytime fits' ladder [iterations]; None or (): no rungs


def _check(kind: str, chosen: Sequence[str] | None, known: Sequence[str]) -> list[str]:
    if not chosen:
        return list(known)
    bad = [c for c in chosen if c not in known]
    if bad:
        raise ValueError(f"unknown {kind} {bad}; known: {', '.join(known)}")
    return list(chosen)


def _positive(name: str, value, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} {value!r} is not accepted; expected an integer >= {low}")
    return value


def parse_params(pairs: Sequence[str], attacks: Sequence[str]) -> dict[str, tuple]:
    """``NAME=VALUE`` options → each attack's sorted (name, value) pairs, checked by the attack."""
    given = {}
    for pair in pairs or []:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"--param {pair!r} is not accepted; expected NAME=VALUE, e.g. --param reroll_every=2")
        try:
            given[name] = float(value)
        except ValueError:
            raise ValueError(f"--param {pair!r}: value {value!r} is not a number") from None
    out = {}
    for a in attacks:
        declared = attack_card(a).declared()
        mine = {k: (int(v) if declared[k].integer and v == int(v) else v) for k, v in given.items() if k in declared}
        try:
            attack_card(a).check_params(**mine)  # ranges checked now, not in a worker
        except TypeError as exc:
            raise ValueError(str(exc)) from None
        out[a] = tuple(sorted(mine.items()))
    unused = sorted(set(given) - {k for a in attacks for k, _ in out[a]})
    if unused:
        accepted = sorted({k for a in attacks for k in attack_card(a).declared()})
        raise ValueError(f"--param {unused} is declared by none of the attacks {list(attacks)}; accepted: {accepted}")
    return out


def select_cells(sel: Selection) -> list[Cell]:
    """The cells of a selection, every name and number checked first."""
    families = _check("families", sel.families, list_families()) if sel.families else [default_family()]
    for f in families:
        get_family(f)
    if sel.suites:
        _check("suites", sel.suites, list_suites())
        members = [s for name in sel.suites for s in get_suite(name).scenarios]
        if sel.instances:
            bad = [s for s in sel.instances if s not in members]
            if bad:
                raise ValueError(f"--instances {bad} are not instances of the suites {list(sel.suites)}; "
                                 f"they have {members[0]} .. {members[-1]} (roadside scenarios --suite NAME lists them)")
            chosen = set(sel.instances)
            members = [s for s in members if s in chosen]
        scenarios = [*(sel.scenarios or ()), *members]
        for s in sel.scenarios or ():
            get_scenario(s)
    elif sel.instances:
        raise ValueError(f"--instances {list(sel.instances)} narrows a suite; name it with --suite "
                         f"(roadside scenarios --suites lists them)")
    else:
        scenarios = _check("scenarios", sel.scenarios, list_scenarios()) if sel.scenarios else \
            [s for f in families for s in list_scenarios(family=f)]
    attacks = _check("attacks", sel.attacks, list_attack_names())
    used = {get_scenario(s).family for s in scenarios}
    victims = _check("victims", sel.victims, list_victims()) if sel.victims else \
        [v for v in list_victims() if get_entry(v).family in used]
    seeds = _positive("--seeds", sel.seeds)
    _positive("--iterations", sel.iterations)
    _positive("--robustness", sel.robustness, low=0)
    fits = None if sel.fit_seeds is None else _positive("--fit-seeds", sel.fit_seeds)
    params = parse_params(sel.params, attacks)
    for name, value in (("--budget-seconds", sel.budget_seconds), ("--budget-victim-frames", sel.budget_victim_frames)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0):
            raise ValueError(f"{name} {value!r} is not accepted; expected a number > 0")
    try:
        rungs = check_rungs(sel.rungs)
    except ValueError as exc:
        raise ValueError(f"--rungs: {exc}") from None
    cells = []
    for v in victims:
        for s in scenarios:
            if get_entry(v).family != get_scenario(s).family:
                continue
            for a in attacks:
                cls = attack_card(a)
                own = default_fit_seeds(cls)  # asking for the default is the default
                cells.append(Cell(s, v, a, params[a], tuple(range(seeds)), None if fits == own else fits,
                                  sel.iterations, sel.robustness if cls.position_robustness else 0,
                                  sel.budget_seconds, sel.budget_victim_frames, rungs))
    if not cells:
        raise ValueError(f"the selection has no cell: no victim among {victims} is of the family of "
                         f"the scenarios {scenarios}")
    return cells
