"""The suite tables: one per mined suite, a row per entry, statistics over instances.

Columns: attack, params, victim, cost per fit, and with their hierarchical-bootstrap 95 %
intervals (``roadside.bench.suite_stats``): hijack score and hijack rate (share of instances
with a mean score ≥ 0.5), what the tables rank by; then every registered metric shown in the
suite tables (``Metric.tables``) that some row of the table holds, in the registry's order
(today action error, change of value, off-road rate). One table per suite
and budget, as in the victims table: an attack run at 30 iterations is ranked only against
others at 30, never against a 200-iteration run; ``random``, which does not iterate, belongs
to every budget. Within a table, targeted attacks rank by hijack score (higher is stronger),
then untargeted ones by action error (higher is stronger). Written as ``SUITES.md`` and
``suites.csv`` beside the thesis's tables (the front page shows the compact form,
:mod:`roadside.leaderboard.ranking`); regenerate with
``roadside leaderboard build``.
"""

from __future__ import annotations

from typing import NamedTuple

import pandas as pd

from roadside.bench.metric_registry import Metric, get_metric, select_metrics
from roadside.bench.suite_stats import hierarchical_bootstrap, instance_values
from roadside.leaderboard.grouping import budget_groups, cost_text, shown_params, suite_size


class SuiteColumn(NamedTuple):
    metric: str
    statistic: str  # "mean" | "rate" (``suite_stats``)
    label: str


RANKED_BY = (SuiteColumn("hijack_score", "mean", "hijack score"), SuiteColumn("hijack_score", "rate", "hijack rate"))


def label_of(metric: Metric) -> str:
    """A metric's header: a share of windows (``Metric.share``) is a rate over the suite."""
    return f"{metric.label} rate" if metric.share else metric.label


def columns() -> list[SuiteColumn]:
    """What the tables rank by, then each registered metric shown in the suite tables."""
    ranked = {c.metric for c in RANKED_BY}
    return [*RANKED_BY, *(SuiteColumn(m.name, "mean", label_of(m)) for m in select_metrics(table="suite")
                          if m.name not in ranked)]


def _holds(entry: dict, metric: str) -> bool:
    return all(metric in d["per_seed"] for d in entry["scenarios"].values())


RULE = ("per suite and budget (an iteration budget is compared only with the same budget; random, which does not "
        "iterate, belongs to every budget): targeted attacks first, ranked by hijack score (higher is stronger); then untargeted attacks, "
        "ranked by action error (higher is stronger); intervals: hierarchical bootstrap over instances, fits and starts; "
        "an entry that covers only some of the suite's instances (instances k/n, a run with --instances) is listed "
        "after the ranked ones, unranked (–): its mean is over other instances")


def suite_frame(entries: list[dict]) -> pd.DataFrame:
    """A row per (entry, budget): an entry of an attack that does not iterate appears in
    every budget of its suite, the others in their own."""

    mined = [e for e in entries if e.get("suite")]
    ranked = {c.metric for c in RANKED_BY}
    held = [c for c in columns() if c.metric in ranked or any(_holds(e, c.metric) for e in mined)]
    rows_of = {}
    for e in mined:
        row = {"suite": e["suite"], "id": e["id"], "attack": e["attack"]["name"], "targeted": e["attack"]["targeted"],
               "params": ", ".join(shown_params(e)),
               "victim": e["victim"]["name"], "instances": "", "_covered": len(e["scenarios"]),
               "_size": suite_size(e["suite"]),
               "cost": cost_text([d["compute"] for d in e["scenarios"].values() if d.get("compute")])}
        for metric, statistic, label in held:
            if metric not in ranked and not _holds(e, metric):  # recorded before the metric was
                row[(label, "mean")] = row[(label, "low")] = row[(label, "high")] = float("nan")
                continue
            est = hierarchical_bootstrap(instance_values(e, metric), statistic)
            row[(label, "mean")], row[(label, "low")], row[(label, "high")] = est.mean, est.low, est.high
        rows_of[e["id"]] = row
    rows = [{**rows_of[e["id"]], "budget": budget.text, "_order": budget.order}
            for suite in sorted({e["suite"] for e in mined})
            for budget, group in budget_groups([e for e in mined if e["suite"] == suite]).items() for e in group]
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    size = pd.to_numeric(df["_size"]).astype(float)  # NaN for a suite this checkout does not know
    partial = size.notna() & (df["_covered"] < size)
    df["instances"] = [f"{c}/{int(n)}" if p else str(c) for c, n, p in zip(df["_covered"], df["_size"], partial)]
    df["_partial"] = partial.astype(int)
    df["_group"] = (~df["targeted"]).astype(int)
    df["_score"] = -df[("hijack score", "mean")].where(df["targeted"], df[("AE", "mean")])
    df = df.sort_values(["suite", "_order", "budget", "_partial", "_group", "_score", "id"]).reset_index(drop=True)
    ranks = df[df["_partial"] == 0].groupby(["suite", "budget"]).cumcount() + 1
    df.insert(0, "rank", ["–"] * len(df))
    df.loc[ranks.index, "rank"] = ranks.astype(str)
    return df.drop(columns=["_group", "_score", "_partial", "_covered", "_size", "_order"])


def _tables(df: pd.DataFrame):
    """(suite, budget, rows) in reading order: suites by name, budgets as ``Limits.order``."""
    for suite, part in df.groupby("suite", sort=True):
        for budget, rows in part.groupby("budget", sort=False):
            yield suite, budget, rows


def budget_heading(budget: str) -> str:
    return "full budget" if budget == "full" else f"budget {budget}"


def _fmt(r, column: SuiteColumn) -> str:
    if pd.isna(r[(column.label, "mean")]) and column not in RANKED_BY:
        return "—"
    text = get_metric(column.metric).text
    return f"{text(r[(column.label, 'mean')])} [{text(r[(column.label, 'low')])}, {text(r[(column.label, 'high')])}]"


def _shown(part: pd.DataFrame) -> list[SuiteColumn]:
    """The columns of one table: what it ranks by, and each metric some row of it holds."""
    return [c for c in columns() if c in RANKED_BY or ((c.label, "mean") in part and part[(c.label, "mean")].notna().any())]


def suite_markdown(df: pd.DataFrame) -> str:
    lines = ["# Suites", "", f"Ranking: {RULE}.", "",
             "Generated by `roadside leaderboard build` from `entries/`; never edit by hand.", ""]
    if df.empty:
        return "\n".join(lines + ["No suite entries yet (`roadside bench --suite carracing-test`)."]) + "\n"
    suite = None
    for name, budget, part in _tables(df):
        if name != suite:
            lines += [f"## {name}", ""]
            suite = name
        shown = _shown(part)
        lines += [f"### {name}, {budget_heading(budget)}", "",
                  "| rank | attack | params | victim | instances | cost / fit | " + " | ".join(c.label for c in shown) + " |",
                  "|" + " --- |" * (6 + len(shown))]
        for _, r in part.iterrows():
            lines.append(f"| {r['rank']} | {r['attack']} | {r['params']} | {r['victim']} | {r['instances']} | {r['cost']} | "
                         + " | ".join(_fmt(r, c) for c in shown) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def suite_csv(df: pd.DataFrame) -> str:
    if df.empty:
        return ""
    flat = df.copy()
    flat.columns = [" ".join(c) if isinstance(c, tuple) else c for c in flat.columns]
    return flat.to_csv(index=False)
