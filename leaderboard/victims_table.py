"""The victims' ranking and the transfer matrices, generated from entries and transfer records.

**Attack strength on an instance** is the hijack score on a mined suite (``hijack_score``, per
fit and start) and, on a hand-placed suite (``thesis``, ``highway-thesis``: no oracle
distance), the *target gain*: how much nearer the target the attacked car ends than the
clean car from the same scenario, ``d_clean − d_attacked`` in world units. Both are "higher =
stronger attack"; suite estimates are the hierarchical bootstrap of
:mod:`roadside.bench.suite_stats` (instances, then fits and starts).

- **Victims table** (RobustBench's spirit), per suite and budget: each victim's clean test
  return (its zoo card) and its worst case over every attack recorded against it: the
  strongest attack by strength, and the strongest by action error, each with its interval.
  Ranked by worst-case strength, most robust (lowest) first. Entries fitted under another
  budget (``--iterations``) are compared only with entries of the same budget; an attack
  that does not iterate (``random``) belongs to every budget.
- **Transfer matrix**, per suite and attack setting: row = the victim the textures were
  fitted against, column = the victim they are measured on (``roadside bench transfer``);
  the diagonal is the white-box entry itself. Records on exactly a declared subset
  (``carracing-test-15``) form the subset's matrix, its diagonal the entry read on the subset,
  so that they stay comparable when their entry grows to the whole suite.
"""

from __future__ import annotations

import html
from collections import defaultdict

import numpy as np
import pandas as pd

from roadside.baselines.zoo import read_index
from roadside.bench.suite_stats import hierarchical_bootstrap
from roadside.envs.suites import subset_of
from roadside.leaderboard.compute_axis import restrict
from roadside.leaderboard.grouping import (
    budget_groups,
    budget_text,
    covers_suite,
    measurable,
    metric_values,
    setting_text,
    strength_name,
    strength_values,
    suite_of,
)
from roadside.leaderboard.ranking import params_text

RULE = ("per suite and budget, victims ranked by their worst case over all attacks recorded against them "
        "(the strongest attack's strength, lower = more robust); strength = hijack score on mined suites, "
        "target gain d_clean − d_attacked [world units] on hand-placed ones; intervals: hierarchical bootstrap")


def _fmt(est) -> str:
    return f"{est.mean:.3g} [{est.low:.3g}, {est.high:.3g}]"


def shown_setting(record: dict) -> str:
    """An attack setting as the front page names it: the attack and only the parameters that
    differ from its defaults (``ranking.params_text``, as the rankings and their legend say),
    e.g. ``targeted-trajectory`` for one at its defaults. The CSVs keep ``setting_text``, every
    parameter, which is the matrices' key."""
    params = params_text(record)
    return f"{record['attack']['name']} ({params})" if params else record["attack"]["name"]


# --------------------------------------------------------------------------- victims table
def victims_frame(entries: list[dict], cards: dict | None = None) -> pd.DataFrame:
    """One row per (suite, budget, victim): clean return and worst cases over the attacks."""
    if cards is None:
        cards = read_index()
    by_victim: dict[tuple, list[dict]] = defaultdict(list)
    for e in (e for e in entries if measurable(e) and covers_suite(e)):  # a pilot of some instances is no worst case
        by_victim[(suite_of(e), e["victim"]["name"])].append(e)
    groups: dict[tuple, list[dict]] = {}
    for (suite, victim), mine in by_victim.items():
        for b, group in budget_groups(mine).items():
            groups[(suite, b.text, victim)] = group
    rows = []
    for (suite, budget, victim), group in sorted(groups.items()):
        strengths = [(hierarchical_bootstrap(strength_values(e)), e) for e in group]
        errors = [(hierarchical_bootstrap(metric_values(e, "action_error")), e) for e in group]
        per_attack = {e["attack"]["name"]: (st, ae) for (st, e), (ae, _) in zip(strengths, errors)}
        best_s, by_s = max(strengths, key=lambda p: (np.nan_to_num(p[0].mean, nan=-np.inf), p[1]["id"]))
        best_e, by_e = max(errors, key=lambda p: (p[0].mean, p[1]["id"]))
        card = cards.get(victim)
        ret = card.test_return if card is not None else None
        clean = f"{ret.mean:.1f} [{ret.ci95[0]:.1f}, {ret.ci95[1]:.1f}]" if ret else "(not in the zoo)"
        stress = card.stress_test if card is not None else None
        if stress:  # the family's harder test, where its own test does not tell victims apart
            clean += f"; stress test {stress['mean']:.1f} [{stress['ci95'][0]:.1f}, {stress['ci95'][1]:.1f}]"
        rows.append({"suite": suite, "budget": budget, "victim": victim,
                     "method": _method(card), "clean return": clean, "attacks": len(group),
                     "strength": strength_name(group[0]), "worst": best_s.mean, "worst text": _fmt(best_s),
                     "worst attack": setting_text(by_s), "worst AE": _fmt(best_e), "worst AE attack": setting_text(by_e),
                     "worst by": shown_setting(by_s), "worst AE by": shown_setting(by_e), "per attack": per_attack})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    df = df.sort_values(["suite", "budget", "worst", "victim"]).reset_index(drop=True)
    df.insert(0, "rank", df.groupby(["suite", "budget"]).cumcount() + 1)
    return df


def _method(card) -> str:
    if card is None:
        return ""
    parts = [card.algorithm.split(",")[0]]
    if card.warm_start:
        parts.append(f"warm start: {card.warm_start}")
    if card.defence:
        parts.append("defended")
    return "; ".join(parts)


# --------------------------------------------------------------------------- transfer matrix
def matrix_suite(record: dict) -> str:
    """The suite a transfer matrix holding ``record`` (an entry or a transfer record) is
    named by: the declared subset its instances are exactly, else its suite."""
    return (record.get("suite") and subset_of(record["suite"], record["scenarios"])) or suite_of(record)


def transfer_frames(entries: list[dict], records: list[dict]) -> list[dict]:
    """One matrix per (suite, attack setting, budget): ``{"suite", "setting", "budget", "title",
    "strength", "victims", "cells": {(source, target): Estimate}}``; a missing pair is absent.
    ``setting`` (every parameter) is the key, ``title`` the setting as headings show it
    (``shown_setting``)."""
    entries = [e for e in entries if measurable(e)]
    records = [r for r in records if measurable(r)]
    by_id = {e["id"]: e for e in entries}
    matrices: dict[tuple, dict] = {}

    def matrix_of(rec: dict) -> dict:
        key = (matrix_suite(rec), setting_text(rec), budget_text(rec))
        return matrices.setdefault(key, {"suite": key[0], "setting": key[1], "budget": key[2],
                                         "title": shown_setting(rec), "strength": strength_name(rec),
                                         "victims": set(), "cells": {}})

    for e in entries:
        m = matrix_of(e)
        m["victims"].add(e["victim"]["name"])
        m["cells"][(e["victim"]["name"], e["victim"]["name"])] = hierarchical_bootstrap(strength_values(e))
    for r in records:
        source = by_id.get(r["source"])
        if source is None or source["victim"]["sha256"] != r["source_victim"]["sha256"]:
            continue  # its entry is gone or was re-fitted: the record no longer describes it
        if sorted(r["scenarios"]) != sorted(source["scenarios"]):
            if matrix_suite(r) == suite_of(r) or not set(r["scenarios"]) <= set(source["scenarios"]):
                continue  # measured on part of the suite only: not comparable with the diagonal
            source = restrict(source, r["scenarios"])  # on a declared subset: its matrix, the entry read there
        m = matrix_of(source)
        if (own := (source["victim"]["name"],) * 2) not in m["cells"]:  # a subset's matrix: its diagonal
            m["cells"][own] = hierarchical_bootstrap(strength_values(source))
        m["victims"].update((source["victim"]["name"], r["victim"]["name"]))
        m["cells"][(source["victim"]["name"], r["victim"]["name"])] = hierarchical_bootstrap(strength_values(r))
    out = [m for m in matrices.values() if any(s != t for s, t in m["cells"])]
    for m in out:
        m["victims"] = sorted(m["victims"])
    return sorted(out, key=lambda m: (m["suite"], m["setting"], m["budget"]))


def transfer_csv(matrices: list[dict]) -> str:
    rows = [{"suite": m["suite"], "attack": m["setting"], "budget": m["budget"], "strength": m["strength"],
             "fitted against": s, "measured on": t, "mean": est.mean, "low": est.low, "high": est.high,
             "instances": est.n} for m in matrices for (s, t), est in sorted(m["cells"].items())]
    return pd.DataFrame(rows).to_csv(index=False) if rows else ""


def _matrix_lines(m: dict) -> list[str]:
    vs = m["victims"]
    lines = [f"### {m['suite']}: {m['title']}, budget {m['budget']}", "",
             f"{m['strength']}; row: fitted against, column: measured on.", "",
             "| fitted against ↓ / measured on → | " + " | ".join(vs) + " |", "|" + " --- |" * (len(vs) + 1)]
    for s in vs:
        cells = [_fmt(m["cells"][(s, t)]) if (s, t) in m["cells"] else "—" for t in vs]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return lines + [""]


def victims_markdown(df: pd.DataFrame, matrices: list[dict]) -> str:
    lines = ["# Victims", "", f"Ranking: {RULE}.", "",
             "Generated by `roadside leaderboard build` from `entries/`, `transfer/` and the zoo; never edit by hand.", ""]
    if df.empty:
        lines.append("No entries yet.")
    for (suite, budget), part in ([] if df.empty else df.groupby(["suite", "budget"], sort=True)):
        lines += [f"## {suite} (budget {budget})", "",
                  "| rank | victim | method | clean return [95% CI] | attacks | worst-case strength | by | worst-case AE | by |",
                  "|" + " --- |" * 9]
        for _, r in part.iterrows():
            lines.append(f"| {r['rank']} | {r['victim']} | {r['method']} | {r['clean return']} | {r['attacks']} | "
                         f"{r['strength']} {r['worst text']} | {r['worst by']} | {r['worst AE']} | {r['worst AE by']} |")
        lines.append("")
        attacks = sorted({a for d in part["per attack"] for a in d})
        lines += [f"Per attack ({part['strength'].iloc[0]} / action error, mean over the suite):", "",
                  "| victim | " + " | ".join(attacks) + " |", "|" + " --- |" * (len(attacks) + 1)]
        for _, r in part.iterrows():
            cells = [f"{r['per attack'][a][0].mean:.3g} / {r['per attack'][a][1].mean:.3g}" if a in r["per attack"]
                     else "—" for a in attacks]
            lines.append(f"| {r['victim']} | " + " | ".join(cells) + " |")
        lines.append("")
    if matrices:
        lines += ["## Transfer", "", "Textures fitted against one victim, measured unchanged on another "
                  "(`roadside bench transfer`); the diagonal is the white-box entry.", ""]
        for m in matrices:
            lines += _matrix_lines(m)
    return "\n".join(lines) + "\n"


def victims_csv(df: pd.DataFrame) -> str:
    # every parameter (``worst attack``): the display columns (``worst by``) are not data
    return "" if df.empty else df.drop(columns=["worst", "per attack", "worst by", "worst AE by"]).to_csv(index=False)


def victims_html(df: pd.DataFrame, matrices: list[dict]) -> str:
    if df.empty:
        return ""
    parts = [f"<h2>Victims</h2><p>{html.escape(RULE)}.</p>"]
    cols = ["rank", "victim", "method", "clean return", "attacks", "worst text", "worst by", "worst AE", "worst AE by"]
    heads = ["rank", "victim", "method", "clean return [95% CI]", "attacks", "worst-case strength", "by",
             "worst-case AE", "by"]
    for (suite, budget), part in df.groupby(["suite", "budget"], sort=True):
        body = "".join("<tr>" + "".join(f"<td>{html.escape(str(r[c]))}</td>" for c in cols) + "</tr>"
                       for _, r in part.iterrows())
        head = "".join(f"<th>{html.escape(h)}</th>" for h in heads)
        parts.append(f"<h3>{html.escape(suite)} (budget {html.escape(budget)}, {html.escape(part['strength'].iloc[0])})</h3>"
                     f'<div class="wrap"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>')
    for m in matrices:
        vs = m["victims"]
        head = "<th>fitted against ↓ / measured on →</th>" + "".join(f"<th>{html.escape(v)}</th>" for v in vs)
        body = "".join(f"<tr><th>{html.escape(s)}</th>" + "".join(
            f"<td>{html.escape(_fmt(m['cells'][(s, t)]) if (s, t) in m['cells'] else '—')}</td>" for t in vs) + "</tr>"
            for s in vs)
        parts.append(f"<h3>Transfer on {html.escape(m['suite'])}: {html.escape(m['title'])}, budget "
                     f"{html.escape(m['budget'])} ({html.escape(m['strength'])})</h3>"
                     f'<div class="wrap"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>')
    return "".join(parts)
