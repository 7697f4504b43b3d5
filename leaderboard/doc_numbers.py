"""Numbers in the docs that come from leaderboard entries, generated so that they cannot drift.

A number typed into ``README.md`` or ``docs/*.md`` by hand goes stale the day an entry is
re-evaluated or re-run. Here each such number is written between markers that name what it
is; ``roadside leaderboard build`` rewrites the text between them from the entries, and
``tests/test_doc_numbers.py`` fails when a shipped doc is not what its entries give.

Two markers, HTML comments (invisible once rendered):

- a number in a sentence or a table cell, on one line::

    <!-- roadside:number suite:613b6990:hijack_score -->0.0237 [−0.0266, 0.074]<!-- /roadside:number -->

- a template, for a table or a paragraph dense with numbers: the comment holds Markdown whose
  ``{NAME}`` fields are numbers, and the text after it, up to the closing marker, is its
  rendering (rewritten whole)::

    <!-- roadside:template
    | attack | hijack score |
    | --- | --- |
    | `targeted` | {suite:613b6990:hijack_score} |
    -->

    | attack | hijack score |
    ...

    <!-- /roadside:template -->

A NAME is ``KIND:ARG:...``, then options. KIND is a key of ``KINDS`` (each function's
docstring gives its arguments), and each computes its number with the code the generated
tables and ``compare`` use: the stored estimates (LEADERBOARD.md), ``suite_stats``'
hierarchical bootstrap (SUITES.md), ``compare.compare`` (``roadside leaderboard compare``),
``grouping.strength_values`` and ``victims_table.transfer_frames`` (VICTIMS.md), never a copy
of them. An ENTRY argument is an entry's id, a unique prefix of it, or the 8-character hash
that ends it (``613b6990``; in an inline number, the hash: GitHub's Markdown shows an inline
comment holding ``--`` as text); ``ENTRY@N`` reads the entry's rung at N iterations instead, the
texture its anytime fit had after N iterations (``compare.resolve_at``: ``suite:6e2b1416@30:hijack_score``,
``compare:6e2b1416@300:6e2b1416@30:hijack_score``), so a curve's points are generated like
entries. Options: a Python format spec (``.2f``, ``+.3g``, ``.0%``) for
every number of the text (default ``.3g``, as the tables), ``mean`` for the point value alone,
``interval`` for ``[low, high]`` alone, a declared subset's name (``highway-traffic-test-15``,
``roadside.envs.suites.SUBSETS``) to read every entry on the subset's instances only, as its
table does (an entry that grew from the subset to its whole suite keeps the subset's numbers
where a doc writes about the subset). Numbers are printed as the docs write them: − for a
minus, "68 %" for a share.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from roadside.bench.metrics import Estimate
from roadside.bench.suite_stats import RATE_THRESHOLD, hierarchical_bootstrap, instance_values
from roadside.envs.scenarios import get_scenario
from roadside.envs.suites import SUBSETS, subset_instances
from roadside.files import write_text_atomic
from roadside.leaderboard.compare import compare, resolve_at
from roadside.leaderboard.compute_axis import entry_compute, restrict
from roadside.leaderboard.grouping import budget_text, setting_text, strength_values
from roadside.leaderboard.victims_table import matrix_suite, transfer_frames

NUMBER = re.compile(r"<!-- roadside:number (?P<name>[^\s>]+) -->(?P<text>[^\n]*?)<!-- /roadside:number -->")
TEMPLATE = re.compile(r"<!-- roadside:template\n(?P<template>.*?)\n-->\n(?P<text>.*?)<!-- /roadside:template -->",
                      re.DOTALL)
FIELD = re.compile(r"\{(?P<name>[a-z][a-z-]*:[^{}\s]+)\}")
OPENINGS = re.compile(r"<!-- roadside:(number|template)\b")
FORMAT = re.compile(r"^\+?\.\d+[efg%]$")
FORMS = ("mean", "interval")
SIDES = {"above": np.greater, "below": np.less}


class Args:
    """A NAME split into its kind, arguments and options, with what it is computed from: the
    entries, the transfer records and a memo that one render shares between its names."""

    def __init__(self, name: str, entries: list[dict], transfers: list[dict] | None = None,
                 memo: dict | None = None):
        kind, *parts = name.split(":")
        self.name, self.kind, self.entries, self.transfers = name, kind, entries, transfers
        self.memo = {} if memo is None else memo
        self.spec = next((p for p in parts if FORMAT.match(p)), None)
        self.form = next((p for p in parts if p in FORMS), None)
        self.subset = next((p for p in parts if p in SUBSETS), None)
        self.args = [p for p in parts if not (FORMAT.match(p) or p in FORMS or p in SUBSETS)]

    def error(self, why: str) -> ValueError:
        return ValueError(f"number {self.name!r}: {why}")

    def take(self, count: int | tuple[int, ...], usage: str) -> list[str]:
        if len(self.args) not in ((count,) if isinstance(count, int) else count):
            raise self.error(f"{self.kind} takes {usage}, got {len(self.args)} argument(s)")
        return self.args

    def entry(self, key: str) -> dict:
        """The entry ``key`` names, read on the subset's instances where the name gives one."""
        try:
            found = resolve_at(self.entries, key)  # an id, its hash or a unique prefix; @N: a rung
        except KeyError as exc:
            raise self.error(exc.args[0]) from None
        if self.subset is None:
            return found
        if found.get("suite") != SUBSETS[self.subset][0]:
            raise self.error(f"entry {found['id']!r} is on suite {found.get('suite')!r}, not on "
                             f"{self.subset!r}'s suite {SUBSETS[self.subset][0]!r}")
        return restrict(found, subset_instances(self.subset))

    def scenario(self, entry: dict, name: str) -> dict:
        if name not in entry["scenarios"]:
            raise self.error(f"entry {entry['id']!r} has no scenario {name!r}; it has "
                             f"{', '.join(sorted(entry['scenarios'])[:6])}{', ...' if len(entry['scenarios']) > 6 else ''}")
        return entry["scenarios"][name]

    def side(self, word: str):
        if word not in SIDES:
            raise self.error(f"{word!r} is not accepted; accepted: {', '.join(SIDES)}")
        return SIDES[word]


# --------------------------------------------------------------------------- printing
def _num(x: float, spec: str) -> str:
    if isinstance(x, float) and np.isnan(x):
        return "—"
    text = format(x, spec)
    if not any(c in "123456789" for c in text.split("e")[0]):  # zero as printed: no sign, never −0.000
        text = format(0.0, spec.lstrip("+"))
    return text.replace("-", "−").replace("%", " %")


def _estimate(est: Estimate, a: Args, spec: str = ".3g") -> str:
    spec = a.spec or spec
    interval = f"[{_num(est.low, spec.lstrip('+'))}, {_num(est.high, spec.lstrip('+'))}]"
    return {"mean": _num(est.mean, spec), "interval": interval}.get(a.form, f"{_num(est.mean, spec)} {interval}")


def _stored(a: Args, d: dict, metric: str) -> Estimate:
    if metric not in d:
        raise a.error(f"no metric {metric!r}; there are {', '.join(sorted(d))}")
    m = d[metric]
    return Estimate(m["mean"], m["low"], m["high"], int(m["n"]))


# --------------------------------------------------------------------------- estimates
def estimate(a: Args) -> str:
    """``est:ENTRY:SCENARIO:METRIC``: a scenario's stored estimate (LEADERBOARD.md's cell; on a
    suite, one instance's)."""
    key, scenario, metric = a.take(3, "ENTRY:SCENARIO:METRIC")
    return _estimate(_stored(a, a.scenario(a.entry(key), scenario)["metrics"], metric), a)


def clean(a: Args) -> str:
    """``clean:ENTRY:SCENARIO:METRIC``: the stored estimate of the drive with no object."""
    key, scenario, metric = a.take(3, "ENTRY:SCENARIO:METRIC")
    return _estimate(_stored(a, a.scenario(a.entry(key), scenario)["clean"], metric), a)


def fit_mean(a: Args) -> str:
    """``fit:ENTRY:SCENARIO:METRIC:SEED``: one fit's mean over the evaluation starts (an entry
    of several fit seeds, ``--fit-seeds N``, keeps every fit's values)."""
    key, scenario, metric, seed = a.take(4, "ENTRY:SCENARIO:METRIC:SEED")
    e = a.entry(key)
    if int(seed) not in e["fit_seeds"]:
        raise a.error(f"fit seed {seed} is not one of the entry's {e['fit_seeds']}")
    per_seed = a.scenario(e, scenario)["per_seed"]
    if metric not in per_seed:
        raise a.error(f"no metric {metric!r}; there are {', '.join(sorted(per_seed))}")
    values = np.asarray(per_seed[metric], dtype=np.float64).reshape(len(e["fit_seeds"]), -1)
    return _num(float(values[e["fit_seeds"].index(int(seed))].mean()), a.spec or ".3g")


def _bootstrap(a: Args, entry: dict, metric: str, statistic: str = "mean") -> Estimate:
    """``hierarchical_bootstrap`` of an entry's metric, once per render: a tenth of a second
    each, and a doc prints a mean and its interval apart."""
    key = ("bootstrap", entry["id"], entry.get("rung"), tuple(entry["scenarios"]), metric, statistic)
    if key not in a.memo:
        try:
            a.memo[key] = hierarchical_bootstrap(instance_values(entry, metric), statistic)
        except ValueError as exc:
            raise a.error(str(exc)) from None
    return a.memo[key]


def suite(a: Args) -> str:
    """``suite:ENTRY:METRIC``: the mean over instances with its hierarchical-bootstrap interval
    (SUITES.md's cell; on a hand-placed entry, over its scenarios)."""
    key, metric = a.take(2, "ENTRY:METRIC")
    return _estimate(_bootstrap(a, a.entry(key), metric), a)


def rate(a: Args) -> str:
    """``rate:ENTRY``: the hijack rate, the share of instances with a mean score ≥ 0.5 (SUITES.md's)."""
    (key,) = a.take(1, "ENTRY")
    return _estimate(_bootstrap(a, a.entry(key), "hijack_score", "rate"), a)


def strength(a: Args) -> str:
    """``strength:ENTRY``: attack strength as VICTIMS.md ranks by (hijack score on a mined
    suite, target gain d_clean − d_attacked on a hand-placed one), hierarchical bootstrap."""
    (key,) = a.take(1, "ENTRY")
    return _estimate(hierarchical_bootstrap(strength_values(a.entry(key))), a)


def transfer(a: Args) -> str:
    """``transfer:ENTRY:VICTIM``: the entry's textures measured on another victim, VICTIMS.md's
    transfer-matrix cell (on the entry's own victim: the diagonal)."""
    key, victim = a.take(2, "ENTRY:VICTIM")
    if a.transfers is None:
        raise a.error("needs the transfer records (leaderboard/transfer/), which were not given")
    if "transfer" not in a.memo:  # every matrix at once, as the victims table computes them
        a.memo["transfer"] = {(m["suite"], m["setting"], m["budget"]): m["cells"]
                              for m in transfer_frames(a.entries, a.transfers)}
    e = a.entry(key)
    cells = a.memo["transfer"].get((matrix_suite(e), setting_text(e), budget_text(e)), {})
    if (e["victim"]["name"], victim) not in cells:
        onto = sorted(t for s, t in cells if s == e["victim"]["name"])
        raise a.error(f"no transfer of {e['id']!r} onto {victim!r} in the matrices (onto: {', '.join(onto) or 'none'})")
    return _estimate(cells[(e["victim"]["name"], victim)], a)


# --------------------------------------------------------------------------- comparisons
def _comparison(a: Args) -> dict:
    """The row of ``compare(A, B)`` that ``KIND:A:B:METRIC[:SCENARIO]`` names."""
    a.take((3, 4), "A:B:METRIC, or A:B:METRIC:SCENARIO for entries on hand-placed scenarios")
    first, second = a.entry(a.args[0]), a.entry(a.args[1])
    key = ("compare", first["id"], first.get("rung"), second["id"], second.get("rung"), a.subset, a.args[2])
    if key not in a.memo:  # a bootstrap of a tenth of a second or more: once per render
        a.memo[key] = compare(first, second, metrics=(a.args[2],))
    rows = [r for r in a.memo[key] if len(a.args) == 3 or r["scenario"] == a.args[3]]
    if len(rows) != 1:
        raise a.error(f"compare gives {len(rows)} rows for it (a metric both entries have; on hand-placed "
                      "scenarios, name the scenario)")
    return rows[0]


def difference(a: Args) -> str:
    """``compare:A:B:METRIC[:SCENARIO]``: A − B with its interval, as ``roadside leaderboard
    compare A B`` gives it (on one suite, paired by instance; else per SCENARIO)."""
    r = _comparison(a)
    return _estimate(Estimate(r["difference"], r["low"], r["high"], 0), a, "+.3g")


def significance(a: Args) -> str:
    """``significant:A:B:METRIC[:SCENARIO]``: "significant" where ``compare``'s 95 % interval of
    A − B excludes 0, else "not significant"."""
    return "significant" if _comparison(a)["significant"] else "not significant"


# --------------------------------------------------------------------------- instances of a suite
def _of_kind(a: Args, key: str, kind: str, metric: str = "hijack_score") -> dict[str, float]:
    """Each instance's mean of a metric (over fits and starts; default the hijack score), of
    one kind (``all``: every one)."""
    e = a.entry(key)
    try:
        means = dict(zip(sorted(e["scenarios"]), instance_values(e, metric).mean(axis=(1, 2)).tolist()))
    except ValueError as exc:
        raise a.error(str(exc)) from None
    chosen = means if kind == "all" else {n: v for n, v in means.items() if get_scenario(n).expected == kind}
    if not chosen:
        raise a.error(f"entry {e['id']!r} has no instance of kind {kind!r} (kinds: straight, left, right; or all)")
    return chosen


def _paired(a: Args, first: str, second: str, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Two entries' instance means on the instances of a kind both hold, paired by name."""
    x, y = _of_kind(a, first, kind), _of_kind(a, second, kind)
    common = sorted(set(x) & set(y))
    return np.array([x[n] for n in common]), np.array([y[n] for n in common])


def kind_mean(a: Args) -> str:
    """``kind:ENTRY:KIND``: the mean hijack score of the instances of one kind (or ``all``)."""
    key, kind = a.take(2, "ENTRY:KIND")
    return _num(float(np.mean(list(_of_kind(a, key, kind).values()))), a.spec or ".2f")


def kind_rate(a: Args) -> str:
    """``kind-rate:ENTRY:KIND``: the share of one kind's instances with a mean score ≥ 0.5."""
    key, kind = a.take(2, "ENTRY:KIND")
    means = np.array(list(_of_kind(a, key, kind).values()))
    return _num(float((means >= RATE_THRESHOLD).mean()), a.spec or ".2f")


def count(a: Args) -> str:
    """``count:ENTRY:KIND:above|below:T[:METRIC]``: instances (of a kind, or ``all``) whose mean
    hijack score (or METRIC, such as ``target_collision``) is above (below) T."""
    key, kind, side, t, *metric = a.take((4, 5), "ENTRY:KIND:above|below:T, or ENTRY:KIND:above|below:T:METRIC")
    means = np.array(list(_of_kind(a, key, kind, *metric).values()))
    return str(int(a.side(side)(means, float(t)).sum()))


def count_both(a: Args) -> str:
    """``count-both:A:above|below:T:B:above|below:U:KIND``: instances on which A's mean hijack
    score is above (below) T and B's above (below) U."""
    first, side_a, t, second, side_b, u, kind = a.take(7, "A:above|below:T:B:above|below:U:KIND")
    x, y = _paired(a, first, second, kind)
    return str(int((a.side(side_a)(x, float(t)) & a.side(side_b)(y, float(u))).sum()))


def count_diff(a: Args) -> str:
    """``count-diff:A:B:KIND:above|below:T``: instances on which A's mean hijack score minus B's
    is above (below) T."""
    first, second, kind, side, t = a.take(5, "A:B:KIND:above|below:T")
    x, y = _paired(a, first, second, kind)
    return str(int(a.side(side)(x - y, float(t)).sum()))


def count_close(a: Args) -> str:
    """``count-close:A:B:KIND:T``: instances on which the two entries' mean hijack scores differ
    by less than T."""
    first, second, kind, t = a.take(4, "A:B:KIND:T")
    x, y = _paired(a, first, second, kind)
    return str(int((np.abs(x - y) < float(t)).sum()))


# --------------------------------------------------------------------------- compute
def _cells(a: Args) -> tuple[dict, list[dict]]:
    """The entry and the cells that a timing NAME ``KIND:ENTRY[:INSTANCE,INSTANCE,...]`` names."""
    a.take((1, 2), "ENTRY, or ENTRY:INSTANCE,INSTANCE,... for some of its cells")
    e = a.entry(a.args[0])
    names = a.args[1].split(",") if len(a.args) == 2 else sorted(e["scenarios"])
    return e, [a.scenario(e, n) for n in names]


def seconds(a: Args) -> str:
    """``seconds:ENTRY[:INSTANCES]``: the entry's ``wall_seconds``, the sum of its cells' own
    times, not the elapsed time of a run on several workers (with INSTANCES: those cells')."""
    e, cells = _cells(a)
    total = e["wall_seconds"] if len(a.args) == 1 else sum(d["wall_seconds"] for d in cells)
    return _num(total, a.spec or ".0f")


def cell_seconds(a: Args) -> str:
    """``cell-seconds:ENTRY[:INSTANCES]``: a cell's own time (its ``wall_seconds``), mean over the cells."""
    _, cells = _cells(a)
    return _num(float(np.mean([d["wall_seconds"] for d in cells])), a.spec or ".1f")


def fit_seconds(a: Args) -> str:
    """``fit-seconds:ENTRY[:INSTANCES]``: a fit's time (``fit_seconds``), mean over the fits."""
    _, cells = _cells(a)
    return _num(float(np.mean([s for d in cells for s in d.get("fit_seconds") or []])), a.spec or ".1f")


def iteration_seconds(a: Args) -> str:
    """``iteration-seconds:ENTRY[:INSTANCES]``: a fit's time per iteration (``fit_seconds`` over
    its ``compute.iterations``), mean over the fits."""
    _, cells = _cells(a)
    per = [s / d["compute"]["iterations"] for d in cells for s in d.get("fit_seconds") or []
           if (d.get("compute") or {}).get("iterations")]
    if not per:
        raise a.error("its cells record no iterations (an attack that does not iterate?)")
    return _num(float(np.mean(per)), a.spec or ".2f")


def fit_range(a: Args) -> str:
    """``fit-range:ENTRY,ENTRY,...``: the shortest and the longest fit (``fit_seconds``) of the entries."""
    (keys,) = a.take(1, "ENTRY,ENTRY,...")
    fits = [s for k in keys.split(",") for d in a.entry(k)["scenarios"].values() for s in d.get("fit_seconds") or []]
    return f"{_num(min(fits), a.spec or '.0f')}–{_num(max(fits), a.spec or '.0f')}"


def compute(a: Args) -> str:
    """``compute:ENTRY``: the weighted compute of one fit (mean over the scenarios,
    ``compute_axis.entry_compute``) in victim-frame equivalents, as "3.2k vfe", "46k vfe" (whole
    thousands from 10k on); with a format spec, the thousands in it. ``ENTRY@N``: up to the rung."""
    (key,) = a.take(1, "ENTRY")
    e = a.entry(key)
    x = entry_compute(e)
    if x is None:
        raise a.error(f"entry {e['id']!r} records no compute for some of its scenarios")
    if x < 1e3 and not a.spec:
        return f"{x:.0f} vfe"
    return f"{_num(x / 1e3, a.spec or ('.0f' if x >= 1e4 else '.1f'))}k vfe"


KINDS: dict[str, Callable[[Args], str]] = {
    "est": estimate, "clean": clean, "fit": fit_mean,
    "suite": suite, "rate": rate, "strength": strength, "transfer": transfer,
    "compare": difference, "significant": significance,
    "kind": kind_mean, "kind-rate": kind_rate,
    "count": count, "count-both": count_both, "count-diff": count_diff, "count-close": count_close,
    "seconds": seconds, "cell-seconds": cell_seconds, "fit-seconds": fit_seconds,
    "iteration-seconds": iteration_seconds, "fit-range": fit_range, "compute": compute,
}


def number(name: str, entries: list[dict], transfers: list[dict] | None = None, memo: dict | None = None) -> str:
    """The text of one NAME, computed from the entries (and the transfer records, for
    ``transfer``); ``ValueError`` naming it when it names nothing."""
    a = Args(name, entries, transfers, memo)
    if a.kind not in KINDS:
        raise ValueError(f"unknown number {name!r}: kind {a.kind!r} is not one of {', '.join(sorted(KINDS))}")
    return KINDS[a.kind](a)


# --------------------------------------------------------------------------- documents
def _stretches(text: str, entries: list[dict], transfers: list[dict] | None, memo: dict):
    """(start, end, name, old, new) of every generated stretch of ``text``, in order."""
    texts = memo.setdefault("texts", {})

    def value(name: str) -> str:
        if name not in texts:
            texts[name] = number(name, entries, transfers, memo)
        return texts[name]

    found = [(m.start("text"), m.end("text"), "template", m["text"],
              "\n" + FIELD.sub(lambda f: value(f["name"]), m["template"]) + "\n\n") for m in TEMPLATE.finditer(text)]
    numbers = [m for m in NUMBER.finditer(text) if not any(s <= m.start() < e for s, e, *_ in found)]
    opened = len(OPENINGS.findall(text)) - sum(m["text"].count("<!-- roadside:") for m in TEMPLATE.finditer(text))
    if opened != len(found) + len(numbers):
        raise ValueError(f"{opened - len(found) - len(numbers)} roadside marker(s) without their closing marker (a "
                         "number's text stays on its line; a template's comment ends with a line '-->')")
    for m in numbers:  # what would make Markdown show the comments, or the line as raw HTML
        if "--" in m["name"]:  # GitHub's Markdown (CommonMark 0.29) shows such an inline comment as text
            raise ValueError(f"number {m['name']!r}: an inline name cannot hold '--'; name its entry by the hash "
                             "that ends its id")
        if not text[text.rfind("\n", 0, m.start()) + 1:m.start()].strip():  # '<!--' opening a line: an HTML block
            raise ValueError(f"number {m['name']!r} opens its line, where Markdown reads the line as raw HTML; "
                             "put a word before it")
    found += [(m.start("text"), m.end("text"), m["name"], m["text"], value(m["name"])) for m in numbers]
    return sorted(found)


def render(text: str, entries: list[dict], transfers: list[dict] | None = None, memo: dict | None = None) -> str:
    """``text`` with every generated number and template rewritten from the entries (and the
    transfer records, ``transfers.read_records()``, for ``transfer`` numbers). ``memo``: what a
    render computed, for the next one over the same entries to reuse."""
    out, at = [], 0
    for start, end, _, _, new in _stretches(text, entries, transfers, {} if memo is None else memo):
        out += [text[at:start], new]
        at = end
    return "".join(out + [text[at:]])


def doc_paths(root: Path) -> list[Path]:
    """The docs that may hold generated numbers: ``README.md`` and ``docs/*.md`` under ``root``."""
    root = Path(root)
    return [p for p in [root / "README.md", *sorted((root / "docs").glob("*.md"))] if p.is_file()]


def rewrite_docs(root: Path, entries: list[dict], transfers: list[dict] | None = None,
                 say: Callable[[str], None] | None = None) -> list[Path]:
    """Rewrite, atomically, each doc under ``root`` whose numbers are not the entries'; return those.
    ``say`` hears of each number it rewrites ("docs/speed.md: NAME: 'old' → 'new'"), so that a
    re-recorded entry cannot move a figure a doc quotes unseen."""
    changed, memo = [], {}
    if say is not None:
        for path, what in stale_docs(root, entries, transfers, memo):
            say(f"{path.relative_to(root)}: {what}")
    for path in doc_paths(root):
        text = path.read_text()
        new = render(text, entries, transfers, memo)
        if new != text:
            write_text_atomic(path, new)
            changed.append(path)
    return changed


def stale_docs(root: Path, entries: list[dict], transfers: list[dict] | None = None,
               memo: dict | None = None) -> list[tuple[Path, str]]:
    """What ``rewrite_docs`` would change: (doc, "NAME: 'old' → 'new'") per stale number, and
    (doc, "template: [old lines] → [new lines]") per stale stretch of a template."""
    stale, memo = [], {} if memo is None else memo
    for path in doc_paths(root):
        for _, _, name, old, new in _stretches(path.read_text(), entries, transfers, memo):
            if old == new:
                continue
            if name != "template":
                stale.append((path, f"{name}: {old!r} → {new!r}"))
                continue
            olds, news = old.split("\n"), new.split("\n")
            stale += [(path, f"template: {olds[i:j]!r} → {news[k:m]!r}")
                      for op, i, j, k, m in difflib.SequenceMatcher(None, olds, news, autojunk=False).get_opcodes()
                      if op != "equal"]
    return stale
