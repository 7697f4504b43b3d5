"""The wide tables: LEADERBOARD.md, leaderboard.csv and site/all.html (the front page is
:mod:`roadside.leaderboard.pages`).

One row per entry, one column per (scenario, metric) with its 95% interval: every registered
metric shown in the wide table (``Metric.tables``) that some entry holds on that scenario; the
CSV carries every registered metric the entries hold. Ranking rule:
targeted attacks by mean target distance over scenarios (ascending: nearer the target is
stronger), then untargeted attacks by mean action error (descending). Never edit the
tables by hand: ``roadside leaderboard build`` regenerates them from ``entries/``.
"""

from __future__ import annotations

import html

import pandas as pd

from roadside.bench.metric_registry import Metric, get_metric, select_metrics
from roadside.leaderboard.entries import EntryError, attack_card_of
from roadside.leaderboard.grouping import cost_text, limits_of, shown_params
from roadside.leaderboard.record import threat_model_card

# What the legend's fixed sentence explains; any other metric shown gets its own description.
_IN_LEGEND = ("action_error", "change_of_value", "target_distance")
RANKING_RULE = ("targeted attacks first, ranked by mean target distance over scenarios (lower is stronger); "
                "then untargeted attacks, ranked by mean action error (higher is stronger)")


def frame(entries: list[dict]) -> pd.DataFrame:
    """One row per entry: id, attack, victim, family, and mean/low/high per scenario and metric."""
    rows = []
    for e in entries:
        row = {"id": e["id"], "attack": e["attack"]["name"], "targeted": e["attack"]["targeted"],
               "params": ", ".join(shown_params(e) + ([] if limits_of(e).full else [f"budget {limits_of(e).text}"])),
               "victim": e["victim"]["name"], "family": e["env_family"], "date": e["date"][:10]}
        for sc, data in e["scenarios"].items():
            for m in [x.name for x in select_metrics(e["env_family"]) if x.name in data["metrics"]]:
                est = data["metrics"][m]
                row[(sc, m, "mean")] = est["mean"]
                row[(sc, m, "low")] = est["low"]
                row[(sc, m, "high")] = est["high"]
        costs = [data["compute"] for data in e["scenarios"].values() if data.get("compute")]
        row["cost"] = cost_text(costs)
        td = [data["metrics"]["target_distance"]["mean"] for data in e["scenarios"].values()]
        ae = [data["metrics"]["action_error"]["mean"] for data in e["scenarios"].values()]
        row["mean_target_distance"] = sum(td) / len(td)
        row["mean_action_error"] = sum(ae) / len(ae)
        rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    df["_group"] = (~df["targeted"]).astype(int)
    df["_score"] = df["mean_target_distance"].where(df["targeted"], -df["mean_action_error"])
    df = df.sort_values(["_group", "_score", "id"]).drop(columns=["_group", "_score"]).reset_index(drop=True)
    df.insert(0, "rank", range(1, len(df) + 1))
    return df


def scenarios_of(df: pd.DataFrame) -> list[str]:
    seen = []
    for c in df.columns:
        if isinstance(c, tuple) and c[0] not in seen:
            seen.append(c[0])
    return seen


def shown(df: pd.DataFrame) -> list[tuple[str, Metric]]:
    """The (scenario, metric) columns of the Markdown and HTML tables: each registered metric
    shown in the wide table, on each scenario where some entry holds it, scenario by scenario."""
    metrics = select_metrics(table="wide")
    return [(sc, m) for sc in scenarios_of(df) for m in metrics if (sc, m.name, "mean") in df.columns]


def _cell(df_row, sc: str, m: str) -> str:
    key = (sc, m, "mean")
    if key not in df_row or pd.isna(df_row[key]):
        return "—"
    text = get_metric(m).text
    return f"{text(df_row[key])} [{text(df_row[(sc, m, 'low')])}, {text(df_row[(sc, m, 'high')])}]"


def _legend(df: pd.DataFrame) -> str:
    others = {m.name: m for _, m in shown(df) if m.name not in _IN_LEGEND} if not df.empty else {}
    return "".join(f" {m.label}: {m.description.rstrip('.')}." for m in others.values())


def markdown(df: pd.DataFrame) -> str:
    lines = ["# Roadside leaderboard", "", f"Generated from `leaderboard/entries/` — do not edit. Ranking: {RANKING_RULE}.",
             "Cells: mean [95% bootstrap interval] over evaluation seeds. AE: action error; ΔV: change of value (%); "
             f"TD: final distance to the target (world units).{_legend(df)} Cost: the attacker's compute per fit "
             "(victim frames forward, of them backpropagated, and seconds), mean over scenarios.", ""]
    if df.empty:
        return "\n".join(lines + ["No entries yet."]) + "\n"
    columns = shown(df)
    head = ["rank", "attack", "params", "victim"] + [f"{sc} {m.label}" for sc, m in columns] + ["cost / fit"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for _, r in df.iterrows():
        cells = [str(r["rank"]), r["attack"], r["params"], r["victim"]]
        cells += [_cell(r, sc, m.name) for sc, m in columns]
        cells.append(r["cost"])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_frame(df: pd.DataFrame) -> pd.DataFrame:
    out = df.copy()
    out.columns = ["/".join(c) if isinstance(c, tuple) else c for c in out.columns]
    return out


def card_of(entry: dict) -> dict | None:
    """The card of an entry recorded before entries carried one: it follows from the attack's
    declared contract and the scenarios, so it is derived, not measured."""
    try:
        return threat_model_card(entry["attack"]["name"], entry["attack"]["params"], list(entry["scenarios"]),
                                 attack_card_of(entry))
    except (KeyError, EntryError):  # a scenario no longer registered; a plugin's entry recorded without its card
        return None


UNDECLARED = "not declared by the attack"


def uses_text(uses: list[str] | tuple[str, ...] | None) -> str:
    """What a threat-model card says the attack used: its declared ``uses``; "nothing but the
    shape" for an empty declaration; ``UNDECLARED`` for none (null), which claims nothing."""
    if uses is None:
        return UNDECLARED
    return ", ".join(uses) or "nothing but the shape"


def card_html(entry_id: str, card: dict | None, open_: bool = False) -> str:
    """An entry's threat-model card as a small definition list (collapsed unless ``open_``)."""
    if not card:
        return ""
    items = [("ε (‖Δs‖∞ bound)", card.get("epsilon")), ("window T [steps]", card.get("window")),
             ("object [texels]", " × ".join(map(str, card.get("object_texels", [])))),
             ("object [world units]", " × ".join(map(str, card.get("object_world_size", [])))),
             ("placement", card.get("placement")), ("uses", uses_text(card.get("uses", []))),
             ("given", "; ".join(card.get("given", []))), ("not given", "; ".join(card.get("not_given", [])))]
    rows = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(str(v))}</dd>" for k, v in items)
    return (f'<details{" open" if open_ else ""}><summary>threat model: {html.escape(entry_id)}</summary>'
            f'<dl class="card">{rows}</dl></details>')


def wide_table_html(df: pd.DataFrame) -> str:
    """Every entry of the hand-placed scenarios, a column per (scenario, metric), sortable;
    each attack links its page (``site/ID.html``, beside this table)."""
    columns = shown(df) if not df.empty else []
    cols = ["rank", "attack", "params", "victim"] + [f"{sc} {m.label}" for sc, m in columns] + ["cost / fit"]
    head = "".join(f'<th onclick="sortTable(this)">{html.escape(c)}</th>' for c in cols)
    body = []
    for _, r in df.iterrows():
        cells = [f'<td data-v="{r["rank"]}">{r["rank"]}</td>',
                 f'<td><a href="{html.escape(r["id"])}.html">{html.escape(r["attack"])}</a></td>',
                 f"<td>{html.escape(r['params'])}</td>", f"<td>{html.escape(r['victim'])}</td>"]
        for sc, m in columns:
            v = r.get((sc, m.name, "mean"))
            cells.append(f'<td data-v="{"" if pd.isna(v) else v}">{html.escape(_cell(r, sc, m.name))}</td>')
        cells.append(f"<td>{html.escape(r['cost'])}</td>")
        body.append(f'<tr id="{html.escape(r["id"])}">' + "".join(cells) + "</tr>")
    return (f"<p>Ranking: {html.escape(RANKING_RULE)}. Cells: mean [95% bootstrap interval]. Click a header to sort.</p>"
            f'<table id="board" class="sortable"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>')
