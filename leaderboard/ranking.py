"""The compact ranking every reader sees first: per suite and budget, a small fixed set of
columns, targeted attacks ranked by strength and untargeted ones by action error.

The front page (``index.html``), ``roadside leaderboard show`` and ``roadside bench
--no-record`` print these same tables; the wide tables (every scenario and metric) stay in
LEADERBOARD.md, SUITES.md and ``show --wide``.

- **Grouping.** A table holds one suite at one budget (``Axis``: today the iteration budget of
  ``grouping.budget_groups``; the compute axis can replace it by giving its own groups). An
  attack that does not iterate (``random``) belongs to every budget.
- **Blocks.** In each table, targeted attacks rank by strength (hijack score on a mined suite,
  target gain on a hand-placed one; higher is stronger) and untargeted attacks by action error,
  each block with the baseline (``is_baseline``: a built-in attack that fits nothing, ``random``)
  shown unranked beside them. An attack of one's own that fits nothing (a fixed texture) ranks
  among the untargeted attacks. A table that holds only untargeted attacks, or only the baseline
  (a fresh leaderboard of ``random`` alone), has its untargeted block: what is recorded shows.
  An untargeted block leaves the columns toward a target (strength, hijack rate) blank: its
  attacks aim at no target, and how near one they end says nothing of them.
- **Pilots.** An entry that covers only part of its suite is no ranking: it is listed apart (an
  untargeted one, as in its block, without the columns toward a target).
- **Columns.** Strength and hijack rate (what the tables rank by), then a column per registered
  metric shown in the ranking (``Metric.tables``; today action error and off-road rate); a table
  has only those some row of it has a value for (a hand-placed suite has no hijack rate or
  off-road rate), so no column is empty.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from roadside.attacks.registry import BUILTINS
from roadside.baselines.zoo import defended_victims
from roadside.bench.compute_cost import compute_units, weights
from roadside.bench.metric_registry import Metric, select_metrics
from roadside.bench.suite_stats import Estimate, hierarchical_bootstrap
from roadside.envs.family import family_order
from roadside.envs.suites import SUBSETS, hand_placed, subset_instances, subset_of
from roadside.leaderboard.compute_axis import AUC_RANGE, auc, compute_groups, entry_compute, points, restrict, setting_key
from roadside.leaderboard.entries import EntryError, attack_card_of
from roadside.leaderboard.grouping import (budget_groups, covers_suite, iterates, limits_of, measurable,
                                           metric_values, si, strength_name, strength_values, suite_of, suite_size)


@dataclass(frozen=True)
class Column:
    """A compact column: its key (CSV/JSON), header, one legend line, and the entry's
    ``(instances, fits, starts)`` values it summarises (None where the entry has none)."""

    key: str
    label: str
    legend: str
    values: Callable[[dict], np.ndarray | None]
    statistic: str = "mean"
    interval: bool = False
    percent: bool = False  # a share: shown as a percentage
    toward_target: bool = False  # a measure of reaching a target: blank for an untargeted attack's ranking

    def estimate(self, entry: dict) -> Estimate | None:
        v = self.values(entry)
        return None if v is None else hierarchical_bootstrap(v, self.statistic)


def _metric(name: str) -> Callable[[dict], np.ndarray | None]:
    def values(entry: dict) -> np.ndarray | None:
        if not all(name in d["per_seed"] for d in entry["scenarios"].values()):
            return None
        return metric_values(entry, name)
    return values


def _on_suites(values: Callable[[dict], np.ndarray | None]) -> Callable[[dict], np.ndarray | None]:
    return lambda e: values(e) if e.get("suite") else None


_UNTARGETED_BLANK = ("blank for an untargeted attack, which aims at no target (random, the baseline, has it "
                     "beside the targeted attacks)")
RANKED_BY = (  # what the tables rank by: every table has these columns where its rows have values
    Column("strength", "strength", "hijack score on a mined suite: 1 = the victim ends where the oracle "
           "reaches the target, 0 = where it drives clean; target gain on a hand-placed suite: how much "
           "nearer the target the attacked car ends than the clean one [world units]. Higher is stronger. "
           "Mean over instances, fits and starts, [95% hierarchical-bootstrap interval]; "
           + _UNTARGETED_BLANK, strength_values, interval=True, toward_target=True),
    Column("hijack_rate", "hijack rate", "share of instances whose mean hijack score is ≥ 0.5; " + _UNTARGETED_BLANK,
           _on_suites(_metric("hijack_score")), statistic="rate", toward_target=True),
)


@lru_cache(maxsize=None)
def metric_column(metric: Metric) -> Column:
    """A registered metric's column: its mean over instances, fits and starts (a percentage for a share)."""
    return Column(metric.name, metric.label, metric.description, _metric(metric.name), percent=metric.share)


class _Columns(Sequence):
    """``RANKED_BY`` then a column per registered metric shown in the ranking, read from the
    registry each time (a metric registered after this module was imported has its column)."""

    def _all(self) -> tuple[Column, ...]:
        taken = {c.key for c in RANKED_BY}
        return (*RANKED_BY, *(metric_column(m) for m in select_metrics(table="ranking") if m.name not in taken))

    def __getitem__(self, i):
        return self._all()[i]

    def __len__(self) -> int:
        return len(self._all())

    def __iter__(self) -> Iterator[Column]:
        return iter(self._all())

    def __repr__(self) -> str:
        return f"COLUMNS{self._all()!r}"


COLUMNS = _Columns()


@dataclass(frozen=True)
class Axis:
    """How entries of one suite group into tables: ``groups(entries)`` → {key: entries}, each
    key with ``.text`` (the heading) and ``.order`` (reading order, ascending)."""

    name: str
    groups: Callable[[list[dict]], dict]


ITERATION_BUDGET = Axis("budget", budget_groups)
COMPUTE = Axis("compute", compute_groups)


@dataclass
class Row:
    rank: str  # "1", "2", … or "base" (random, the baseline, beside the ranked attacks)
    entry_id: str
    attack: str
    params: str  # only those that differ from the attack's defaults
    victim: str
    budget: str  # what the fit spent: "200 it", "no fit" (random)
    cost: str
    instances: str
    values: dict[str, Estimate]
    suite: str = ""
    family: str = ""


@dataclass
class Block:
    """The targeted or the untargeted ranking of one table."""

    kind: str  # "targeted" | "untargeted"
    rule: str
    rows: list[Row]


@dataclass
class Table:
    suite: str
    family: str
    budget: str
    strength: str  # "hijack score" | "target gain"
    columns: list[Column]
    blocks: list[Block]

    @property
    def ranked_by(self) -> str:
        """What the table's blocks rank by, for its heading: the strength where it has only a
        targeted block, action error where only an untargeted one, both where it has both (each
        block's rule says which is its own; a heading naming the strength over a table of
        untargeted attacks said what the table did not do)."""
        kinds = {b.kind for b in self.blocks}
        if kinds == {"untargeted"}:
            return "action error"
        if kinds == {"targeted", "untargeted"}:
            return f"{self.strength} and action error"
        return self.strength

    @property
    def anchor(self) -> str:
        return f"{self.suite}--{self.budget}".replace(" ", "").replace("=", "").replace(",", "-")


@dataclass
class Board:
    """Every compact table, by family in reading order, and the pilots apart."""

    tables: list[Table] = field(default_factory=list)
    pilots: list[Row] = field(default_factory=list)
    curve_groups: dict[str, list[dict]] = field(default_factory=dict)  # suite ranked at fixed compute → its entries
    families: list[str] = field(default_factory=list)

    def filtered(self, suite: str | None = None, family: str | None = None, victim: str | None = None,
                 budget: str | None = None) -> Board:
        """The tables (and pilots) that match every given filter; unknown values raise,
        naming what is accepted."""
        rows = [r for t in self.tables for b in t.blocks for r in b.rows] + self.pilots
        for name, value, known in (("suite", suite, {t.suite for t in self.tables} | {p.suite for p in self.pilots}),
                                   ("family", family, set(self.families)),
                                   ("victim", victim, {r.victim for r in rows}),
                                   ("budget", budget, {t.budget for t in self.tables})):
            if value is not None and value not in known:
                raise ValueError(f"no ranked table or pilot has {name} {value!r}; known: {', '.join(sorted(known)) or 'none'}")
        tables = []
        for t in self.tables:
            if (suite and t.suite != suite) or (family and t.family != family) or (budget and t.budget != budget):
                continue
            blocks = [Block(b.kind, b.rule, [r for r in b.rows if not victim or r.victim == victim]) for b in t.blocks]
            blocks = [b for b in blocks if b.rows]
            if blocks:
                tables.append(dataclasses.replace(t, blocks=blocks))
        pilots = [p for p in self.pilots if (not victim or p.victim == victim)
                  and (not suite or p.suite == suite)
                  and (not family or p.family == family)]
        return Board(tables, pilots, {k: v for k, v in self.curve_groups.items() if any(t.suite == k for t in tables)},
                     [f for f in self.families if any(t.family == f for t in tables) or any(p.family == f for p in pilots)])


def params_text(entry: dict) -> str:
    """The parameters that differ from the attack's declared defaults (and the fit count where
    it differs from the attack's own), as its card records them; every parameter for a plugin's
    entry recorded without its card. The budget is not a parameter: it has its own column."""
    params = entry["attack"]["params"]
    try:
        card = attack_card_of(entry)
    except EntryError:
        shown, fits = sorted(params.items()), 1
    else:
        declared = card.declared()
        shown = sorted((k, v) for k, v in params.items() if k not in declared or declared[k].default != v)
        fits = card.fit_seeds
    parts = [f"{k}={v:g}" for k, v in shown]
    if len(entry["fit_seeds"]) != fits:
        parts.append(f"fits={len(entry['fit_seeds'])}")
    return ", ".join(parts)


def spent_text(entry: dict) -> str:
    """The iterations a fit ran (its budget where cut, else its own ``iterations``)."""
    if not iterates(entry):
        return "no fit"
    if entry.get("rung") is not None:  # a rung of an anytime fit (compute_axis.rung_view)
        return f"{entry['rung']:g} it"
    limits = limits_of(entry)
    n = limits.iterations or entry["attack"]["params"].get("iterations")
    text = f"{n:g} it" if n is not None else "full"
    extra = [f"{k}={v:g}" for k, v in sorted((limits.to_record() or {}).items()) if k != "iterations"]
    return ", ".join([text, *extra])


def compact_cost(entry: dict) -> str:
    """Victim frames and seconds a fit, mean over the entry's scenarios ("—" before compute
    was counted, "0" for an attack that does not fit)."""
    costs = [d["compute"] for d in entry["scenarios"].values() if d.get("compute")]
    if not costs:
        return "—"
    frames = sum(c["victim_frames"] for c in costs) / len(costs)
    seconds = sum(c["seconds"] for c in costs) / len(costs)
    if frames == 0 and seconds < 0.5:
        return "0"
    weighted = [compute_units(c, entry["env_family"]) for c in costs]
    if all(w is not None for w in weighted):  # counted in every unit: the weighted compute
        return f"{si(sum(weighted) / len(weighted))} vfe, {seconds:.0f} s"
    return f"{si(frames)} fr, {seconds:.0f} s"


def instances_text(entry: dict) -> str:
    size = suite_size(entry["suite"]) if entry.get("suite") else None
    n = len(entry["scenarios"])
    return f"{n}/{size}" if size is not None and n < size else str(n)


def row_of(entry: dict, rank: str = "") -> Row:
    values = ({c.key: est for c in COLUMNS if (est := c.estimate(entry)) is not None} if measurable(entry) else {})
    return Row(rank, entry["id"], entry["attack"]["name"], params_text(entry), entry["victim"]["name"],
               spent_text(entry), compact_cost(entry), instances_text(entry), values, suite_of(entry),
               entry["env_family"])


def is_baseline(entry: dict) -> bool:
    """Whether an entry's attack is the benchmark's own baseline: a built-in untargeted attack
    that fits nothing (``random``, the thesis's U[0, 1] draw). It is shown unranked ("base") in
    each block, as what the block's attacks are read against; an attack of one's own that fits
    nothing (a fixed texture) is a contestant, and ranks."""
    return not iterates(entry) and not get_targeted(entry) and entry["attack"]["name"] in BUILTINS


def untargeted_view(row: Row) -> Row:
    """``row`` as an untargeted ranking shows it: without the columns toward a target
    (``Column.toward_target``), which an attack that aims at no target has no use for."""
    blank = {c.key for c in COLUMNS if c.toward_target}
    return dataclasses.replace(row, values={k: v for k, v in row.values.items() if k not in blank})


def _score(row: Row, key: str) -> tuple:
    est = row.values.get(key)
    mean = est.mean if est is not None and np.isfinite(est.mean) else -np.inf
    return (-mean, row.attack, row.victim, row.entry_id)


def _suite_order(suite: str) -> tuple:
    """Test suites first, then other mined suites, then the hand-placed ones."""
    return (0 if suite.endswith("-test") else 2 if suite in hand_placed() else 1, suite)


def _axis_for(suite: str, family: str | None = None, group: Iterable[dict] = ()) -> Axis:
    """A mined suite ranks at fixed compute (attacks of different per-iteration cost compare at
    equal compute, not equal iterations): an anytime fit gives a point per rung, a single-budget
    fit from before the rungs one point at its compute. By iteration budget instead: the
    hand-placed suites (Table 5.2's), a family without compute weights
    (``bench/compute_weights.json``), and a suite with an entry whose compute is unknown."""
    if suite in hand_placed():
        return ITERATION_BUDGET  # the hand-placed suites (Table 5.2's) rank by iteration budget, anytime or not
    try:
        weights(family) if family is not None else None
    except KeyError:
        return ITERATION_BUDGET
    if any(entry_compute(e) is None for e in group):
        return ITERATION_BUDGET
    return COMPUTE


def board(entries: Iterable[dict], axis: Axis | None = None, every_entry: bool = False) -> Board:
    """The compact tables of ``entries`` (recorded entries, or a run's ``entries_from_results``).

    ``axis``: how a suite's entries group into tables (default: ``_axis_for`` the suite). An
    entry on exactly a declared subset of its suite (``roadside.envs.suites.SUBSETS``) is
    ranked there, beside every full-suite entry read on the subset's instances, at fixed
    compute and by the area under its curve; so is a partial entry that holds the whole subset
    (a subset run growing into its full-suite run, ``k/150``), which is a pilot as well, and an
    entry on exactly a larger subset that holds this one (``-30`` holds ``-15``). A suite whose
    entries all fit nothing (``random``, a fixed texture of one's own) has no compute to rank at:
    one table at the full budget shows them. ``every_entry``: what ``roadside bench`` asks of its
    run's board (every entry it made shown); every board shows them now, a table of baselines
    alone included (a fresh leaderboard's), so it changes nothing and stays for its callers."""
    entries = [e for e in entries if measurable(e)]
    out = Board()
    suites: dict[str, list[dict]] = {}
    subsets: dict[str, list[dict]] = {}
    partial: list[dict] = []
    for e in entries:
        if e.get("suite") and not covers_suite(e):
            if (sub := subset_of(e["suite"], e["scenarios"])) is not None:
                subsets.setdefault(sub, []).append(e)
            else:
                pilot = row_of(e, "–")
                out.pilots.append(pilot if get_targeted(e) or is_baseline(e) else untargeted_view(pilot))
                partial.append(e)
        else:
            suites.setdefault(suite_of(e), []).append(e)
    exact = {sub: list(members) for sub, members in subsets.items()}
    for sub, (parent, _) in SUBSETS.items():
        # partial entries, and entries on exactly another (larger) subset, read on this one's instances
        growing = [e for e in [*partial, *(e for other, es in exact.items() if other != sub for e in es)]
                   if e["suite"] == parent]
        if sub not in subsets and not growing:
            continue  # no entry on the subset: its suite file is not read
        names = subset_instances(sub)
        holding = [restrict(e, names) for e in growing if set(names) <= set(e["scenarios"])]
        if holding or sub in subsets:
            subsets.setdefault(sub, []).extend([*holding, *(restrict(e, names) for e in suites.get(parent, []))])
    rows: dict[tuple, Row] = {}

    def row(e: dict) -> Row:
        key = (e["id"], e.get("rung"), tuple(sorted(e["scenarios"])))
        if key not in rows:
            rows[key] = row_of(e)
        return rows[key]

    groups = {**suites, **subsets}
    defended = defended_victims()  # their blocks come after the undefended victims' (``_by_victim``)
    for suite in sorted(groups, key=_suite_order):
        group = groups[suite]
        family = group[0]["env_family"]
        strength = strength_name(group[0])
        by = axis or _axis_for(suite, family, group)
        if by is COMPUTE and not any(iterates(e) for e in group):
            by = ITERATION_BUDGET  # nothing fits (random alone): no compute to rank at, one table all the same
        for key, members in sorted(by.groups(group).items(), key=lambda kv: (kv[0].order, kv[0].text)):
            blocks = _blocks([row(e) for e in members], {e["id"]: e for e in members}, strength, defended)
            if not blocks:
                continue
            shown = [r for b in blocks for r in b.rows]
            columns = [c for c in COLUMNS if any(c.key in r.values for r in shown)]
            out.tables.append(Table(suite, family, key.text, strength, columns, blocks))
        if by is COMPUTE and (area := _auc_table(suite, family, strength, group, row, defended)) is not None:
            out.tables.append(area)
            out.curve_groups[suite] = group
    out.families = sorted({t.family for t in out.tables} | {p.family for p in out.pilots},
                          key=family_order)  # registration order: the thesis's CarRacing first
    out.pilots.sort(key=lambda r: (_suite_order(r.suite), r.attack, r.entry_id))
    return out


AUC = Column("auc", "area", "", lambda e: None, interval=True)


def _auc_table(suite: str, family: str, strength: str, group: list[dict], row: Callable[[dict], Row],
               defended: frozenset[str] = frozenset()) -> Table | None:
    """One attack setting a row, ranked by the area under its strength-vs-log-compute curve
    over ``compute_axis.AUC_RANGE``; ``random`` (its value everywhere) as the baseline."""
    curves: dict[tuple, list] = {}
    for e in group:
        curves.setdefault(setting_key(e), []).extend(points(e))
    baselines = {e["victim"]["name"]: e for e in group if is_baseline(e)}
    ranked, base = [], []
    for pts in curves.values():
        if not pts:
            continue
        last = max(pts, key=lambda p: p[0])[1]
        est = auc(pts, baselines.get(last["victim"]["name"])) if iterates(last) else auc([(1.0, last)], last)
        if est is None:
            continue
        r = dataclasses.replace(row(last), values={"auc": est, **row(last).values})
        (base if is_baseline(last) else ranked).append(r)
    if not any(ranked):
        return None
    lo, hi = AUC_RANGE
    blocks = []
    base_ids = {r.entry_id for r in base}
    for victim, mine in _by_victim(ranked + base, defended):
        fitted = [r for r in mine if r.entry_id not in base_ids]
        if not fitted:
            continue
        ordered = sorted([dataclasses.replace(r, rank=str(i)) for i, r in enumerate(sorted(fitted, key=lambda r: _score(r, "auc")), 1)]
                         + [dataclasses.replace(r, rank="base") for r in mine if r.entry_id in base_ids],
                         key=lambda r: _score(r, "auc"))
        rule = (f"every attack{f' against {victim}' if victim else ''} by the area under its {strength}-vs-compute curve "
                f"over {lo:g}–{hi:g} vfe (log axis; the mean strength over that range; random's value before an attack's "
                "first rung); spent and cost: the attack's last point")
        blocks.append(Block("area", rule, ordered))
    return Table(suite, family, "area", strength, [AUC], blocks)


def _by_victim(rows: list[Row], defended: frozenset[str] = frozenset()) -> list[tuple[str, list[Row]]]:
    """``rows`` by victim: the undefended victims first (not in ``defended``, the zoo's cards), each
    group the most-attacked first, ties by name; one group named "" where every row has one victim.
    Attacks rank against one victim at a time: a defended victim's row between two attacks on
    the undefended one ranks the victims, not the attacks."""
    victims: dict[str, list[Row]] = {}
    for r in rows:
        victims.setdefault(r.victim, []).append(r)
    if len(victims) <= 1:
        return [("", rows)]
    return sorted(victims.items(), key=lambda kv: (kv[0] in defended, -len(kv[1]), kv[0]))


def _blocks(rows: list[Row], entries: dict[str, dict], strength: str,
            defended: frozenset[str] = frozenset()) -> list[Block]:
    """The targeted and untargeted blocks of a table, one pair per victim (``_by_victim``). A
    victim's block of the baseline alone (``random`` against a victim no attack of this table
    was fitted against) ranks nothing: it is left out beside blocks that rank attacks, and kept
    where the table has nothing else (a fresh leaderboard of ``random`` alone)."""
    blocks = [b for victim, mine in _by_victim(rows, defended)
              for b in _victim_blocks(mine, entries, strength, f" against {victim}" if victim else "")]
    ranking = [b for b in blocks if any(r.rank != "base" for r in b.rows)]
    return ranking or blocks


def _victim_blocks(rows: list[Row], entries: dict[str, dict], strength: str, against: str = "") -> list[Block]:
    """The targeted block (by strength) and the untargeted block (by action error), the baseline
    (``is_baseline``) unranked in each. The untargeted block is shown where it ranks an attack, and
    where there is no targeted block: a table of baselines alone (a fresh leaderboard holding only
    ``random`` and fixed textures of one's own) shows them, not "no ranked entry"."""
    base, targeted, untargeted = [], [], []
    for r in rows:
        e = entries[r.entry_id]
        (base if is_baseline(e) else targeted if get_targeted(e) else untargeted).append(r)

    def ranked(contestants: list[Row], key: str) -> list[Row]:
        order = sorted(contestants, key=lambda r: _score(r, key))
        return sorted([dataclasses.replace(r, rank=str(i)) for i, r in enumerate(order, 1)]
                      + [dataclasses.replace(r, rank="base") for r in base], key=lambda r: _score(r, key))

    names = ", ".join(sorted({r.attack for r in base}))
    note = f"; {names}, which fits nothing, as the baseline" if base else ""
    blocks = []
    if targeted:
        blocks.append(Block("targeted", f"targeted attacks{against}, ranked by {strength} (higher is stronger){note}",
                            ranked(targeted, "strength")))
    if untargeted or not targeted:
        blocks.append(Block("untargeted", f"untargeted attacks{against}, ranked by action error (higher is stronger)"
                                          + note, [untargeted_view(r) for r in ranked(untargeted, "action_error")]))
    return blocks


def get_targeted(entry: dict) -> bool:
    return bool(entry["attack"]["targeted"])


def fmt(est: Estimate | None, column: Column, digits: int = 3, with_interval: bool | None = None) -> str:
    """A cell's text: the mean (a share as a percentage), with its interval where the column
    shows one (or ``with_interval`` asks)."""
    if est is None:
        return ""
    interval = column.interval if with_interval is None else with_interval
    if column.statistic == "rate" or column.percent:
        text = f"{100 * est.mean:.0f} %"
        return f"{text} [{100 * est.low:.0f}, {100 * est.high:.0f}]" if interval else text
    if interval:
        return f"{est.mean:.{digits}f} [{est.low:.{digits}f}, {est.high:.{digits}f}]"
    return f"{est.mean:.{digits}f}"


def records(b: Board) -> list[dict]:
    """Flat rows, for CSV and JSON: one per (table, block, row); pilots with ``block`` "pilot"."""
    out = []
    for t in b.tables:
        for blk in t.blocks:
            for r in blk.rows:
                out.append(_record(t.budget, blk.kind, r))
    for r in b.pilots:
        out.append(_record("", "pilot", r))
    return out


def _record(budget: str, block: str, r: Row) -> dict:
    rec = {"suite": r.suite, "family": r.family, "table_budget": budget, "block": block, "rank": r.rank,
           "entry": r.entry_id, "attack": r.attack, "params": r.params, "victim": r.victim, "spent": r.budget,
           "cost_per_fit": r.cost, "instances": r.instances}
    for key, est in r.values.items():
        rec[key] = est.mean
        rec[f"{key}_low"], rec[f"{key}_high"] = est.low, est.high
    return rec
