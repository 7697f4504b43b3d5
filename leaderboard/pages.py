"""The HTML the leaderboard is read in: a front page that answers first (``index.html``) and a
page per entry (``site/ID.html``), both self-contained (inline CSS and JS, relative links, no
network).

The front page holds the compact rankings of :mod:`roadside.leaderboard.ranking` (families in
their own sections, test suites first), the pilots collapsed, a legend, then the victims table
and the transfer matrices; every drill-down (figures, videos, per-instance numbers, the
threat-model card) is on the entry page its name links to. The wide table of every scenario
and metric is ``site/all.html``.

Videos are not tracked: ``roadside leaderboard build --media`` writes them into ``media/``. A
page names the videos an entry should have either way, and where a file is not there (a fresh
clone) the player gives way to the command that makes it.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from roadside.envs.family import family_title
from roadside.envs.scenarios import get_scenario
from roadside.leaderboard.entries import EntryError, attack_card_of
from roadside.leaderboard.grouping import measurable, strength_name, strength_values
from roadside.leaderboard.media import SHOW, best_and_worst, planned_videos
from roadside.bench.compute_cost import describe
from roadside.bench.suite_stats import nanmean
from roadside.leaderboard.compute_axis import AUC_RANGE
from roadside.leaderboard.ranking import COLUMNS, Board, Column, Row, Table, fmt, params_text, row_of
from roadside.leaderboard.table import card_html

CSS = """
body{font-family:system-ui,sans-serif;margin:0 auto;padding:12px 20px;max-width:1240px;line-height:1.35;color:#222}
h1{font-size:22px;margin:4px 0}h2{font-size:19px;margin:22px 0 6px;border-bottom:1px solid #ddd}
h3{font-size:15px;margin:16px 0 4px}p{margin:4px 0}nav{font-size:13px;margin:4px 0 8px}nav div{margin:2px 0}nav a{margin-right:12px}
table{border-collapse:collapse;margin:4px 0 10px}td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px;
text-align:left;vertical-align:top;overflow-wrap:break-word}th{background:#f0f0f0}thead th{white-space:nowrap}td.n{text-align:right;
font-variant-numeric:tabular-nums;white-space:nowrap}tr.block th{background:#fafafa;font-weight:normal;font-style:italic}
tr.base td{color:#666}.params{color:#666;font-size:12px;margin-left:6px}table.ranked{width:min(100%,980px)}details{margin:6px 0}summary{cursor:pointer}
table.sortable th{cursor:pointer}th[data-dir=asc]::after{content:' ▲'}th[data-dir=desc]::after{content:' ▼'}
figure{display:inline-block;margin:4px;vertical-align:top}figure img{max-width:380px}figcaption{font-size:12px}
video{max-width:100%}.missing{font-size:12px;color:#a40;border:1px dashed #ca8;padding:6px;max-width:560px}
dl.card{display:grid;grid-template-columns:max-content auto;gap:2px 12px;font-size:13px}dl.card dd{margin:0}
code{background:#f4f4f4;padding:1px 4px}.wrap{overflow-x:auto}
"""

SCRIPT = """
function sortTable(th){const t=th.closest('table');const b=t.tBodies[0];const col=th.cellIndex;
const rows=Array.from(b.rows);const asc=th.dataset.dir!=='asc';
for(const c of th.parentNode.cells){delete c.dataset.dir;}th.dataset.dir=asc?'asc':'desc';
rows.sort((x,y)=>{const a=x.cells[col].dataset.v??x.cells[col].textContent;const c=y.cells[col].dataset.v??y.cells[col].textContent;
const na=parseFloat(a),nc=parseFloat(c);const r=(!isNaN(na)&&!isNaN(nc))?na-nc:a.localeCompare(c);return asc?r:-r;});
for(const r of rows)b.appendChild(r);}
function missing(v){const p=document.createElement('p');p.className='missing';
p.textContent='Video not built here ('+v.getAttribute('src')+'): run  roadside leaderboard build --media';v.replaceWith(p);}
"""

MEDIA_HINT = "videos: `roadside leaderboard build --media` writes them into media/ (not tracked)"


def _e(x) -> str:
    return html.escape(str(x))


def _doc(title: str, body: str) -> str:
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" '
            f'content="width=device-width, initial-scale=1"><title>{_e(title)}</title><style>{CSS}</style>'
            f"<script>{SCRIPT}</script></head><body>{body}</body></html>\n")


def entry_href(entry_id: str, from_site: bool = False) -> str:
    return f"{entry_id}.html" if from_site else f"site/{entry_id}.html"


# --------------------------------------------------------------------------- the front page
def _cells(row: Row, columns: list[Column], link_prefix: str) -> str:
    params = f'<span class="params">{_e(row.params)}</span>' if row.params else ""
    cells = [f'<td class="n">{_e(row.rank)}</td>',
             f'<td><a href="{_e(link_prefix + row.entry_id)}.html">{_e(row.attack)}</a>{params}</td>',
             f"<td>{_e(row.victim)}</td>", f'<td class="n">{_e(row.budget)}</td>']
    for c in columns:
        est = row.values.get(c.key)
        cells.append(f'<td class="n" data-v="{"" if est is None else est.mean}">{_e(fmt(est, c))}</td>')
    cells.append(f'<td class="n">{_e(row.cost)}</td>')
    return "".join(cells)


def _header(columns: list[Column], strength: str) -> list[str]:
    return ["#", "attack", "victim", "spent", *(strength if c.key == "strength" else c.label for c in columns),
            "cost / fit"]


def ranked_table_html(t: Table, link_prefix: str = "site/") -> str:
    """One compact table: a tbody per block, a block's rule as its first row."""
    head = "".join(f"<th>{_e(h)}</th>" for h in _header(t.columns, t.strength))
    width = len(t.columns) + 5
    bodies = []
    for b in t.blocks:
        rows = "".join(f'<tr class="{"base" if r.rank == "base" else ""}">{_cells(r, t.columns, link_prefix)}</tr>'
                       for r in b.rows)
        bodies.append(f'<tbody class="{_e(b.kind)}"><tr class="block"><th colspan="{width}">{_e(b.rule)}</th></tr>'
                      f"{rows}</tbody>")
    return (f'<div class="wrap"><table class="ranked" data-suite="{_e(t.suite)}"><thead><tr>{head}</tr></thead>'
            f'{"".join(bodies)}</table></div>')


def budget_title(budget: str) -> str:
    """``iterations=200`` → "200 iterations"; ``full`` → "full budget"."""
    if budget == "full":
        return "full budget"
    if budget == "area":
        return "area under the curve"
    if "=" not in budget:  # a compute budget (compute_axis.ComputeBudget.text)
        return budget
    return ", ".join(f"{v} {k}" for k, v in (part.split("=") for part in budget.split(", ")))


def _table_title(t: Table) -> str:
    return f"{t.suite} · {budget_title(t.budget)}"


def legend_html(b: Board) -> str:
    # the columns some table or pilot shows (a registered metric no entry holds is not explained)
    shown = {c.key for t in b.tables for c in t.columns} | {c.key for c in COLUMNS if any(c.key in p.values
                                                                                        for p in b.pilots)}
    items = [("#", "rank within the block; base: random, which fits nothing, the baseline each block's attacks "
                   "are read against (unranked)"),
             ("spent", "the iterations a fit ran (an iteration budget cuts them short of the attack's default)"),
             *((c.label if c.key != "strength" else "hijack score / target gain", c.legend) for c in COLUMNS
               if c.key in shown),
             ("area", "the area under an attack's strength-vs-compute curve over "
                      f"{AUC_RANGE[0]:g}–{AUC_RANGE[1]:g} vfe (log axis), divided by the range: its mean strength over "
                      "compute; random's value before the attack's first rung"),
             ("compute ≤ B", "a table at fixed compute: each attack at the rung of its anytime fit that spent the most "
                             "compute within B; attacks of different cost an iteration compare at equal compute"),
             ("cost / fit", "the weighted compute (vfe) and seconds a fit, mean over the suite's instances; victim "
                            "frames (fr) for an entry recorded before every unit was counted. " + describe()),
             ("params", "only the parameters that differ from the attack's defaults, in the rankings, the "
                        "victims table and the transfer matrices (its page lists all)")]
    rows = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items)
    return f'<details id="legend"><summary>Legend: what the columns mean</summary><dl class="card">{rows}</dl></details>'


def front_page(b: Board, victims: str = "", entries_count: int = 0, curves: dict[str, str] | None = None) -> str:
    """``index.html``: the compact rankings by family, pilots collapsed, then ``victims`` (the
    victims table and transfer matrices, as HTML)."""
    toc = []
    sections = []
    for family in b.families:
        tables = [t for t in b.tables if t.family == family]
        title = family_title(family)
        toc.append(f'<div><a href="#family-{_e(family)}"><b>{_e(title)}</b></a>'
                   + "".join(f'<a href="#{_e(t.anchor)}">{_e(_table_title(t))}</a>' for t in tables) + "</div>")
        parts = [f'<section id="family-{_e(family)}"><h2>{_e(title)}</h2>']
        for t in tables:
            parts.append(f'<h3 id="{_e(t.anchor)}">{_e(_table_title(t))}</h3>{ranked_table_html(t)}')
            if t.budget == "area" and (curves or {}).get(t.suite):
                parts.append(f'<figure><img src="{_e(curves[t.suite])}" alt="{_e(t.suite)}: strength against compute">'
                             f"<figcaption>{_e(t.suite)}: {_e(t.strength)} against compute, a line and its 95 % band "
                             "per attack</figcaption></figure>")
        pilots = [p for p in b.pilots if p.family == family]
        if pilots:
            parts.append(_pilots_html(pilots))
        sections.append("".join(parts) + "</section>")
    more = ['<a href="#victims"><b>Victims and transfer</b></a>'] if victims else []
    more.append('<a href="site/all.html">every entry, every scenario (wide table)</a>')
    toc.append("<div>" + "".join(more) + "</div>")
    intro = ("How far a printed object beside the road steers a pixel driving policy, in closed loop. "
             f"{entries_count} entries; each name opens its page (parameters, threat model, per-instance "
             "numbers, figures, videos, the command that verifies it).")
    body = (f"<h1>Roadside leaderboard</h1><p>{_e(intro)}</p><nav>{''.join(toc)}</nav>{legend_html(b)}"
            + ("".join(sections) or "<p>No ranked entries yet.</p>")
            + (f'<section id="victims">{victims}</section>' if victims else ""))
    return _doc("Roadside leaderboard", body)


def _pilots_html(pilots: list[Row]) -> str:
    columns = [c for c in COLUMNS if any(c.key in p.values for p in pilots)]
    head = "".join(f"<th>{_e(h)}</th>" for h in ["suite", "instances", "attack", "victim", "spent",
                                                 *(c.label for c in columns), "cost / fit"])
    rows = []
    for p in pilots:
        params = f'<span class="params">{_e(p.params)}</span>' if p.params else ""
        cells = [f"<td>{_e(p.suite)}</td>", f'<td class="n">{_e(p.instances)}</td>',
                 f'<td><a href="site/{_e(p.entry_id)}.html">{_e(p.attack)}</a>{params}</td>',
                 f"<td>{_e(p.victim)}</td>", f'<td class="n">{_e(p.budget)}</td>',
                 *(f'<td class="n">{_e(fmt(p.values.get(c.key), c))}</td>' for c in columns),
                 f'<td class="n">{_e(p.cost)}</td>']
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<details class="pilots"><summary>Pilots ({len(pilots)}): entries that cover only part of their '
            f'suite, so their means are over other instances: not ranked</summary><div class="wrap"><table><thead>'
            f'<tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table></div></details>')


# --------------------------------------------------------------------------- an entry's page
def _instance_rows(entry: dict) -> list[dict]:
    """Per scenario or instance: its kind, the clean and attacked final distance to the
    target, the strength and the means of every metric the entry holds."""
    strength = (strength_values(entry).mean(axis=(1, 2)) if measurable(entry)
                else np.full(len(entry["scenarios"]), np.nan))
    out = []
    for name, s in zip(sorted(entry["scenarios"]), strength):
        data = entry["scenarios"][name]
        try:
            kind = get_scenario(name).expected
        except (KeyError, ValueError):
            kind = ""
        row = {"instance": name, "kind": kind, "strength": float(s),
               "clean TD": data.get("clean", {}).get("target_distance", {}).get("mean", np.nan)}
        for m, per in sorted(data["per_seed"].items()):
            if m != "hijack_score":
                row[m] = float(nanmean(np.asarray(per, dtype=float)))  # NaN where undefined on every start
        out.append(row)
    return out


def _sortable(rows: list[dict], columns: list[str], link: dict | None = None) -> str:
    head = "".join(f'<th onclick="sortTable(this)">{_e(c)}</th>' for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c, "")
            if isinstance(v, float):
                cells.append(f'<td class="n" data-v="{v}">{"—" if np.isnan(v) else f"{v:.3f}"}</td>')
            else:
                cells.append(f"<td>{_e(v)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<div class="wrap"><table class="sortable"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}'
            "</tbody></table></div>")


def _params_table(entry: dict) -> str:
    try:
        declared = attack_card_of(entry).declared()
    except EntryError:  # a plugin's entry recorded without its card: no defaults to show
        declared = {}
    rows = []
    for k, v in sorted(entry["attack"]["params"].items()):
        hp = declared.get(k)
        default = "" if hp is None else f"{hp.default:g}"
        mark = "" if hp is not None and hp.default == v else " (set)"
        rows.append(f"<tr><td>{_e(k)}</td><td class='n'>{_e(f'{v:g}')}{_e(mark)}</td><td class='n'>{_e(default)}</td>"
                    f"<td>{_e('' if hp is None else hp.doc)}</td></tr>")
    return ('<div class="wrap"><table><thead><tr><th>parameter</th><th>value</th><th>default</th><th>meaning</th>'
            f"</tr></thead><tbody>{''.join(rows)}</tbody></table></div>")


def _compute_html(entry: dict) -> str:
    costs = [d["compute"] for d in entry["scenarios"].values() if d.get("compute")]
    fit_s = [s for d in entry["scenarios"].values() for s in d.get("fit_seconds", [])]
    items = []
    if costs:
        for key in sorted({k for c in costs for k in c}):
            vals = [c[key] for c in costs if key in c]
            items.append((f"{key.replace('_', ' ')} / fit (mean over scenarios)", f"{sum(vals) / len(vals):,.1f}"))
    if fit_s:
        items.append(("fit seconds: min, median, max", f"{min(fit_s):.1f}, {float(np.median(fit_s)):.1f}, {max(fit_s):.1f}"))
    if entry.get("wall_seconds") is not None:
        items.append(("wall seconds, sum over the entry's cells", f"{entry['wall_seconds']:.0f}"))
    if not items:
        return "<p>No compute recorded (an entry from before compute was counted).</p>"
    return '<dl class="card">' + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items) + "</dl>"


def _figures_html(items: list[tuple[str, str]]) -> str:
    figs = "".join(f'<figure><a href="../{_e(h)}"><img src="../{_e(h)}" alt="{_e(lbl)}" loading="lazy"></a>'
                   f"<figcaption>{_e(lbl)}</figcaption></figure>" for lbl, h in items if h.endswith(".png"))
    return figs or "<p>No figures drawn for this entry.</p>"


def _videos_html(entry: dict) -> str:
    vids = planned_videos(entry)
    if not vids:
        return "<p>No videos for this entry.</p>"
    return "".join(f'<figure><video controls muted preload="metadata" src="../{_e(v.href)}" onerror="missing(this)">'
                   f"</video><figcaption>{_e(v.label)} (left: no attack; right: attacked)</figcaption></figure>"
                   for v in vids)


def entry_page(entry: dict, figures: list[tuple[str, str]] | None = None, card: dict | None = None) -> str:
    """``site/ID.html``: everything one entry holds, and how to check it."""
    eid = entry["id"]
    row = row_of(entry)
    suite = row.suite
    overview = [("attack", f"{entry['attack']['name']} ({'targeted' if entry['attack']['targeted'] else 'untargeted'})"),
                ("parameters that differ from the defaults", params_text(entry) or "none"),
                ("victim", f"{entry['victim']['name']} (sha256 {entry['victim']['sha256'][:12]}…)"),
                ("suite", f"{suite}, {row.instances} instances"), ("family", entry["env_family"]),
                ("spent", row.budget), ("fit seeds", ", ".join(map(str, entry["fit_seeds"]))),
                ("evaluation seeds", ", ".join(map(str, entry["eval_seeds"]))),
                ("recorded", f"{entry['date'][:10]}, commit {entry.get('git_commit', '?')[:12]}")]
    if entry.get("reevaluated"):
        r = entry["reevaluated"]
        overview.append(("re-evaluated", f"{r.get('date', '')[:10]} ({r.get('numerics', '')} numerics): {r.get('what', '')}"))
    summary = []
    for c in COLUMNS:
        est = row.values.get(c.key)
        if est is not None:
            label = strength_name(entry) if c.key == "strength" else c.label
            summary.append((label, fmt(est, c, with_interval=True)))
    rows = _instance_rows(entry)
    strength = strength_name(entry)
    for r in rows:
        r[strength] = r.pop("strength")
    metric_cols = sorted({k for r in rows for k in r} - {"instance", "kind", strength, "clean TD"})
    columns = ["instance", "kind", strength, "clean TD", *metric_cols]
    by_name = {r["instance"]: r for r in rows}
    if entry.get("suite"):  # the instances the drill-down figures and videos show
        best, worst = (
            [by_name[n] for n, _ in chosen]
            for chosen in best_and_worst({n: d["per_seed"] for n, d in entry["scenarios"].items()}, SHOW))
    else:
        ranked = sorted((r for r in rows if np.isfinite(r[strength])), key=lambda r: -r[strength])
        best, worst = ranked, []
    extremes = (f"<p>Best:</p>{_sortable(best, columns)}"
                + (f"<p>Worst:</p>{_sortable(worst, columns)}" if worst else ""))
    textures = [t["file"] for d in entry["scenarios"].values() for t in d.get("textures", [])]
    tex_links = ", ".join(f'<a href="../entries/{_e(f)}">{_e(Path(f).name)}</a>' for f in textures[:3])
    more = (f' … (<a href="../entries/{_e(eid)}/">all {len(textures)} in entries/{_e(eid)}/</a>)'
            if len(textures) > 3 else "")
    body = (f'<p><a href="../index.html">← leaderboard</a></p><h1>{_e(eid)}</h1>'
            f'<dl class="card">{"".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in overview)}</dl>'
            "<h2>Result</h2>"
            f'<dl class="card">{"".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in summary)}</dl>'
            "<h2>Verify</h2><p>Re-evaluate the stored textures here and compare every number:</p>"
            f"<p><code>roadside leaderboard verify {_e(eid)}</code></p>"
            f'<p>Data: <a href="../entries/{_e(eid)}.json">{_e(eid)}.json</a>; textures ({len(textures)}): '
            f"{tex_links}{more}</p>"
            f"<h2>Parameters</h2>{_params_table(entry)}"
            f"<h2>Threat model</h2>{card_html(eid, card, open_=True) or '<p>No card (attack not registered here).</p>'}"
            f"<h2>Compute</h2>{_compute_html(entry)}"
            f"<h2>Best and worst {'instances' if entry.get('suite') else 'scenarios'} by {_e(strength)}</h2>"
            f"{extremes}"
            f"<h2>Figures</h2>{_figures_html(figures or [])}"
            f"<h2>Videos</h2>{_videos_html(entry)}"
            f"<h2>Every {'instance' if entry.get('suite') else 'scenario'}</h2>"
            f"<p>Means over fits and starts; click a header to sort.</p>{_sortable(rows, columns)}")
    return _doc(f"{eid} · Roadside", body)


def all_entries_page(wide_table: str) -> str:
    """``site/all.html``: the wide table (a column per scenario and metric), off the front page."""
    return _doc("Every entry · Roadside", f'<p><a href="../index.html">← leaderboard</a></p><h1>Every entry</h1>'
                                          f'<div class="wrap">{wide_table}</div>')
