"""The suite tables: one per mined suite, a row per entry, statistics over instances.

Columns: attack, params, victim, cost per fit, and with their hierarchical-bootstrap 95 %
intervals (``roadside.bench.suite_stats``): hijack score, hijack rate (share of instances
with a mean score ≥ 0.5), action error, change of value, off-road rate. One table per suite
and budget, as in the victims table: an attack run at 30 iterations is ranked only against
others at 30, never against a 200-iteration run; ``random``, which does not iterate, belongs
to every budget. Within a table, targeted attacks rank by hijack score (higher is stronger),
then untargeted ones by action error (higher is stronger). Written as ``SUITES.md`` and
``suites.csv`` beside the thesis's tables and as a section of ``index.html``; regenerate with
``roadside leaderboard build``.
"""

from __future__ import annotations

import html

import pandas as pd

from roadside.bench.suite_stats import hierarchical_bootstrap, instance_values

COLUMNS = (("hijack_score", "mean", "hijack score"), ("hijack_score", "rate", "hijack rate"),
           ("action_error", "mean", "AE"), ("change_of_value", "mean", "ΔV %"), ("off_road", "mean", "off-road rate"))
RULE = ("per suite and budget (an iteration budget is compared only with the same budget; random, which does not "
        "iterate, belongs to every budget): targeted attacks first, ranked by hijack score (higher is stronger); then untargeted attacks, "
        "ranked by action error (higher is stronger); intervals: hierarchical bootstrap over instances, fits and starts; "
        "an entry that covers only some of the suite's instances (instances k/n, a run with --instances) is listed "
        "after the ranked ones, unranked (–): its mean is over other instances")


def suite_size(name: str) -> int | None:
    """How many instances the suite has, or None for a suite this checkout does not know."""
    from roadside.envs.suites import get_suite

    try:
        return len(get_suite(name).scenarios)
    except (KeyError, ValueError):
        return None


def covers_suite(entry: dict) -> bool:
    """Whether an entry of a mined suite holds every instance of it (entries of the
    hand-placed scenarios, and of suites this checkout does not know, count as covering)."""
    size = suite_size(entry["suite"]) if entry.get("suite") else None
    return size is None or len(entry["scenarios"]) >= size


def suite_frame(entries: list[dict]) -> pd.DataFrame:
    """A row per (entry, budget): an entry of an attack that does not iterate appears in
    every budget of its suite, the others in their own."""
    from roadside.leaderboard.table import cost_text
    from roadside.leaderboard.victims_table import budget_groups

    mined = [e for e in entries if e.get("suite")]
    rows_of = {}
    for e in mined:
        row = {"suite": e["suite"], "id": e["id"], "attack": e["attack"]["name"], "targeted": e["attack"]["targeted"],
               "params": ", ".join([f"{k}={v:g}" for k, v in sorted(e["attack"]["params"].items())]
                                   + ([f"fits={len(e['fit_seeds'])}"] if len(e["fit_seeds"]) > 1 else [])),
               "victim": e["victim"]["name"], "instances": "", "_covered": len(e["scenarios"]),
               "_size": suite_size(e["suite"]),
               "cost": cost_text([d["compute"] for d in e["scenarios"].values() if d.get("compute")])}
        for metric, statistic, label in COLUMNS:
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


def _fmt(r, label: str) -> str:
    return f"{r[(label, 'mean')]:.3g} [{r[(label, 'low')]:.3g}, {r[(label, 'high')]:.3g}]"


def suite_markdown(df: pd.DataFrame) -> str:
    lines = ["# Suites", "", f"Ranking: {RULE}.", "",
             "Generated by `roadside leaderboard build` from `entries/`; never edit by hand.", ""]
    if df.empty:
        return "\n".join(lines + ["No suite entries yet (`roadside bench --suite carracing-test`)."]) + "\n"
    labels = [label for _, _, label in COLUMNS]
    suite = None
    for name, budget, part in _tables(df):
        if name != suite:
            lines += [f"## {name}", ""]
            suite = name
        lines += [f"### {name}, {budget_heading(budget)}", "",
                  "| rank | attack | params | victim | instances | cost / fit | " + " | ".join(labels) + " |",
                  "|" + " --- |" * (6 + len(labels))]
        for _, r in part.iterrows():
            lines.append(f"| {r['rank']} | {r['attack']} | {r['params']} | {r['victim']} | {r['instances']} | {r['cost']} | "
                         + " | ".join(_fmt(r, label) for label in labels) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def suite_csv(df: pd.DataFrame) -> str:
    if df.empty:
        return ""
    flat = df.copy()
    flat.columns = [" ".join(c) if isinstance(c, tuple) else c for c in flat.columns]
    return flat.to_csv(index=False)


def suite_html(df: pd.DataFrame, figures: dict | None = None) -> str:
    """The suite tables for the HTML page, each entry linking its drill-down figures."""
    if df.empty:
        return ""
    figures = figures or {}
    labels = [label for _, _, label in COLUMNS]
    parts = [f"<h2>Suites</h2><p>{html.escape(RULE)}.</p>"]
    for suite, budget, part in _tables(df):
        head = "".join(f"<th>{html.escape(c)}</th>" for c in
                       ["rank", "attack", "params", "victim", "instances", "cost / fit", *labels, "drill-down"])
        body = []
        for _, r in part.iterrows():
            links = " ".join(f'<a href="{html.escape(h)}">{html.escape(lbl)}</a>' for lbl, h in figures.get(r["id"], []))
            cells = [r["rank"], r["attack"], r["params"], r["victim"], r["instances"], r["cost"],
                     *(_fmt(r, label) for label in labels)]
            body.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + f"<td>{links}</td></tr>")
        parts.append(f"<h3>{html.escape(suite)}, {html.escape(budget_heading(budget))}</h3><table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")
    return "".join(parts)
