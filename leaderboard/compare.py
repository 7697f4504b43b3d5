"""``compare A B``: per scenario and metric, both values, the difference with its bootstrap
interval, and whether it is significant (the 95% interval excludes 0).

The metrics are the registered ones that ``compare`` shows (``Metric.tables``: "compare" for
hand-placed scenarios, "suite-compare" on a suite), in the registry's order, where both
entries hold them; a row says which entry is the stronger attack where the difference is
significant (``Metric.direction``). It ends with one verdict (``verdict``) on the metric the
ranking itself ranks the two by, paired by instance."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from roadside.bench.metric_registry import get_metric, select_metrics
from roadside.bench.metrics import difference
from roadside.bench.suite_stats import instance_values, paired_difference
from roadside.files import atomic_path
from roadside.leaderboard.compute_axis import at_rung, restrict
from roadside.leaderboard.grouping import iterates, metric_values, strength_name, strength_values


def resolve(entries: list[dict], key: str) -> dict:
    """An entry by id, by its hash (the id's last part, ``53587d09``: what the tables, the docs
    and the commit messages print) or by a unique id prefix; clear errors list the candidates."""
    exact = [e for e in entries if e["id"] == key]
    if exact:
        return exact[0]
    by_hash = [e for e in entries if e["id"].rsplit("--", 1)[-1] == key]
    if len(by_hash) == 1:
        return by_hash[0]
    hits = [e for e in entries if e["id"].startswith(key)]
    if len(hits) == 1:
        return hits[0]
    ids = sorted(e["id"] for e in (hits or entries))
    if not hits:
        raise KeyError(f"no entry matches {key!r}; known ids: {', '.join(ids)}")
    raise KeyError(f"{key!r} is ambiguous; candidates: {', '.join(ids)}")


def resolve_at(entries: list[dict], key: str) -> dict:
    """``resolve``, and ``KEY@N`` for the entry's rung at N iterations: the texture its anytime
    fit had after N iterations, evaluated as the entry's own (``compute_axis.at_rung``), so that a
    curve's points compare like entries (``6e2b1416@300 6e2b1416@30``)."""
    name, at, rung = key.partition("@")
    entry = resolve(entries, name)
    if not at:
        return entry
    if not rung.isdigit() or int(rung) <= 0:
        raise KeyError(f"{key!r}: after '@' comes a rung's iterations, a positive whole number ({name}@30)")
    try:
        return at_rung(entry, int(rung))
    except ValueError as exc:
        raise KeyError(str(exc)) from None


def label(entry: dict) -> str:
    """An entry's id, with ``@N`` for a rung's view."""
    return entry["id"] + (f"@{entry['rung']}" if entry.get("rung") is not None else "")


def compared(table: str, metrics: tuple[str, ...] | None = None) -> list[str]:
    """The metrics ``compare`` shows in ``table`` ("compare" or "suite-compare"), in order
    (``metrics``: only those)."""
    return [m.name for m in select_metrics(table=table) if metrics is None or m.name in metrics]


def __getattr__(name: str):
    if name == "SUITE_METRICS":  # kept for compatibility: read from the registry
        return tuple(compared("suite-compare"))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def stronger(metric: str, difference: float, significant: bool) -> str:
    """"A" or "B", the stronger attack on ``metric`` by a significant A − B, else ""."""
    if not significant or difference == 0:
        return ""
    return "A" if (difference > 0) == (get_metric(metric).direction == "higher") else "B"


def compare(a: dict, b: dict, metrics: tuple[str, ...] | None = None) -> list[dict]:
    """Per scenario and metric (``metrics``: only those; default: all); two entries on the same
    mined suite are compared once over the suite instead, paired by instance (hierarchical
    bootstrap, ``suite_stats``)."""
    if a.get("suite") and a.get("suite") == b.get("suite"):
        return compare_on_suite(a, b, metrics)
    rows = []
    for sc in sorted(set(a["scenarios"]) & set(b["scenarios"])):
        for m in compared("compare", metrics):
            if m not in a["scenarios"][sc]["per_seed"] or m not in b["scenarios"][sc]["per_seed"]:
                continue  # one of them was recorded before the metric was
            va, vb = a["scenarios"][sc]["per_seed"][m], b["scenarios"][sc]["per_seed"][m]
            est, significant = difference(va, vb)
            rows.append({"scenario": sc, "metric": m, "a": sum(va) / len(va), "b": sum(vb) / len(vb),
                         "difference": est.mean, "low": est.low, "high": est.high, "significant": significant,
                         "stronger": stronger(m, est.mean, significant)})
    return rows


def format_rows(a: dict, b: dict, rows: list[dict]) -> str:
    out = [f"A = {label(a)}", f"B = {label(b)}", "",
           f"{'scenario':10s} {'metric':16s} {'A':>10s} {'B':>10s} {'A − B':>10s}  95% interval         significant"]
    for r in rows:
        out.append(f"{r['scenario']:10s} {r['metric']:16s} {r['a']:10.4g} {r['b']:10.4g} {r['difference']:10.4g}  "
                   f"[{r['low']:8.4g}, {r['high']:8.4g}]  {'yes' if r['significant'] else 'no'}")
    return "\n".join(out)


def on_shared_instances(a: dict, b: dict) -> tuple[list[str], dict, dict]:
    """The instances two suite entries share (in name order) and each entry cut down to them,
    so that values are paired by instance; ``ValueError`` if they share none."""
    common = sorted(set(a["scenarios"]) & set(b["scenarios"]))
    if not common:
        raise ValueError(f"entries {a['id']!r} and {b['id']!r} share no instance of suite {a['suite']!r}")
    only = lambda e: {**e, "scenarios": {n: e["scenarios"][n] for n in common}}  # noqa: E731
    return common, only(a), only(b)


def compare_on_suite(a: dict, b: dict, metrics: tuple[str, ...] | None = None) -> list[dict]:
    common, a_shared, b_shared = on_shared_instances(a, b)
    rows = []
    for m in compared("suite-compare", metrics):
        if not all(m in e["scenarios"][n]["per_seed"] for e in (a_shared, b_shared) for n in common):
            continue  # one of them was recorded before the metric was
        va, vb = instance_values(a_shared, m), instance_values(b_shared, m)
        est = paired_difference(va, vb)
        significant = not (est.low <= 0.0 <= est.high)
        rows.append({"scenario": f"{a['suite']} ({len(common)})", "metric": m, "a": float(va.mean()),
                     "b": float(vb.mean()), "difference": est.mean, "low": est.low, "high": est.high,
                     "significant": significant, "stronger": stronger(m, est.mean, significant)})
    return rows


def ranking_metric(a: dict, b: dict) -> tuple[str, Callable[[dict], np.ndarray]]:
    """The metric the ranking orders ``a`` and ``b`` by, and its ``(instances, fits, starts)``
    values: strength where both are targeted or a baseline beside targeted attacks (``random``,
    which fits nothing) — the hijack score on a mined suite, the target gain (the clean car's
    target distance less the attacked one's) on the hand-placed scenarios; action error where an
    untargeted attack that fits is one of them. Higher is stronger for each."""
    targeted = [bool(e["attack"]["targeted"]) for e in (a, b)]
    if any(targeted) and all(t or not iterates(e) for t, e in zip(targeted, (a, b))):
        return strength_name(a), strength_values
    return "action error", lambda e: metric_values(e, "action_error")


def verdict(a: dict, b: dict) -> str:
    """One line: which entry is the stronger attack on the ranking's own metric
    (``ranking_metric``), by how much, with the 95% interval of the difference, paired over the
    instances both hold (hierarchical bootstrap: the same instances drawn for both, fits and
    starts within each); "not enough evidence" where that interval holds 0."""
    name, values = ranking_metric(a, b)
    common = sorted(set(a["scenarios"]) & set(b["scenarios"]))
    if not common:
        return (f"verdict: none: A and B share no instance (A: {_where(a)}, B: {_where(b)}); "
                "a verdict pairs the two by instance")
    try:
        est = paired_difference(values(restrict(a, common)), values(restrict(b, common)))
    except KeyError as exc:
        return f"verdict: none: {name} needs {exc.args[0]!r} on every shared instance, and one of them lacks it"
    n = f"paired over {len(common)} instance{'s' * (len(common) != 1)}"
    if not all(math.isfinite(x) for x in (est.mean, est.low, est.high)):
        return f"verdict: none: {name} is undefined on these instances ({n})"
    if est.low <= 0.0 <= est.high:
        return (f"verdict ({name}): not enough evidence; A − B = {est.mean:.3g} [{est.low:.3g}, {est.high:.3g}] "
                f"holds 0, {n}")
    who, by, low, high = ("A", est.mean, est.low, est.high) if est.mean > 0 else ("B", -est.mean, -est.high, -est.low)
    return f"verdict ({name}): {who} is stronger by {by:.3g} [{low:.3g}, {high:.3g}], {n}"


def _where(entry: dict) -> str:
    return f"suite {entry['suite']!r}" if entry.get("suite") else f"scenarios {', '.join(sorted(entry['scenarios']))}"


PLOTTED = (("hijack_score", "hijack score"), ("target_distance", "final distance to the target"))


def plot_on_suite(a: dict, b: dict, path, kinds: dict[str, str] | None = None):
    """Per instance of the suite, A's value against B's (mean over fits and starts), for the
    hijack score and the final target distance, coloured by the instance's kind: where the
    means of ``compare`` hide which instances moved, this shows them. ``kinds``: instance →
    kind (default: each instance's scenario's ``expected``). Returns the PNG's path."""
    if not (a.get("suite") and a.get("suite") == b.get("suite")):
        raise ValueError(f"a plot needs two entries on one suite; got suites {a.get('suite')!r} and {b.get('suite')!r}")
    from roadside.envs.scenarios import get_scenario  # lazy: only a plot reads the scenarios and draws
    from roadside.leaderboard.figures import KIND_COLORS, _plt

    common, a_shared, b_shared = on_shared_instances(a, b)
    if kinds is None:
        kinds = {n: get_scenario(n).expected for n in common}
    plt = _plt()
    fig, axes = plt.subplots(1, len(PLOTTED), figsize=(5.2 * len(PLOTTED), 5))
    for ax, (metric, title) in zip(axes, PLOTTED):
        va = instance_values(a_shared, metric).mean(axis=(1, 2))
        vb = instance_values(b_shared, metric).mean(axis=(1, 2))
        for kind, color in KIND_COLORS.items():
            sel = [i for i, n in enumerate(common) if kinds.get(n) == kind]
            ax.scatter(va[sel], vb[sel], s=14, color=color, alpha=0.75, label=f"{kind} ({len(sel)})")
        lo, hi = float(min(va.min(), vb.min())), float(max(va.max(), vb.max()))
        ax.plot([lo, hi], [lo, hi], color="0.5", lw=1, ls="--")
        ax.set_xlabel(f"A: {title}")
        ax.set_ylabel(f"B: {title}")
        ax.set_title(f"{title}: mean A {va.mean():.3g}, B {vb.mean():.3g}", fontsize=10)
        ax.legend(fontsize=8)
    fig.suptitle(f"{a['suite']}, {len(common)} instances\nA = {label(a)}\nB = {label(b)}", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:  # never a half-written figure
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
