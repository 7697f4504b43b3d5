"""The adaptive evaluation of a defended victim: its worst case over every attack recorded
against it on a suite, and the classic signs of gradient masking, each flagged only by a paired
test over instances (a flag needs significance, not a point difference).

On each suite ranked at fixed compute (``compute_axis``), for every victim whose zoo card says
``defence``:

- **worst case**: the strongest point (any attack, any rung) within the largest compute budget;
- **query-only beats gradients at equal compute**: a query-only attack's point (its threat-model
  card uses no victim gradients) against the strongest gradient attack's point that spent no
  more compute; flagged where the paired difference's 95 % interval lies above 0 on the defended
  victim but not on an undefended victim of the family (the same rung against its own strongest
  gradient point): where the query-only attack wins on both, the gradient attack is weak there,
  which says nothing of the defence;
- **the curve stops rising**: a gradient attack's last rung against its rung at about a tenth of
  the compute; flagged where the rise is not significant on the defended victim while the same
  attack's rise on an undefended victim of the family, on the same instances, is.

A larger ε not helping is the third classic sign; it is reported as not measured until entries at
another ε exist.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

from roadside.attacks import get_attack_class
from roadside.baselines.zoo import read_index
from roadside.bench.suite_stats import Estimate, hierarchical_bootstrap, paired_difference
from roadside.leaderboard.compute_axis import BUDGETS, points
from roadside.leaderboard.grouping import iterates, strength_values


@dataclass
class Finding:
    suite: str
    victim: str
    worst: Estimate | None
    worst_by: str
    flags: list[tuple[str, str, Estimate | None, bool]]  # (sign, what was compared, paired difference, flagged)


def _query_only(entry: dict) -> bool:
    try:
        return "victim gradients" not in get_attack_class(entry["attack"]["name"]).uses
    except KeyError:
        return False


def _label(entry: dict, compute: float) -> str:
    rung = entry.get("rung")
    return f"{entry['attack']['name']}{f' @{rung} it' if rung else ''} ({compute / 1e3:.3g}k vfe)"


def findings(groups: dict[str, list[dict]], cards: dict | None = None) -> list[Finding]:
    """``groups``: suite → its entries (``Board.curve_groups``)."""
    cards = read_index() if cards is None else cards
    defended = {name for name, card in cards.items() if getattr(card, "defence", "")}
    out = []
    for suite, group in sorted(groups.items()):
        for victim in sorted({e["victim"]["name"] for e in group} & defended):
            mine = [e for e in group if e["victim"]["name"] == victim and iterates(e)]
            pts = [(c, v) for e in mine for c, v in points(e) if c <= max(BUDGETS)]
            if not pts:
                continue
            scored = [(hierarchical_bootstrap(strength_values(v)), c, v) for c, v in pts]
            worst, wc, wv = max(scored, key=lambda s: s[0].mean)
            flags = []
            family = group[0]["env_family"]
            undefended = [e for e in group if e["victim"]["name"] not in defended and e["env_family"] == family]
            twin_pts = [(c, v) for e in undefended if iterates(e) for c, v in points(e) if c <= max(BUDGETS)]
            for c, v in (p for p in pts if _query_only(p[1])):
                diff, what = _query_gap(c, v, pts)
                if diff is None:
                    continue
                twin = next(((tc, tv) for tc, tv in twin_pts if tv["attack"]["name"] == v["attack"]["name"]
                             and tv.get("rung") == v.get("rung")), None)
                twin_diff, twin_what = _query_gap(*twin, twin_pts) if twin else (None, "")
                # a masking sign is a gap the undefended victim does not show: there, the query-only
                # attack beating the gradient one says the gradient attack is weak, not the defence strong
                flagged = diff.low > 0 and not (twin_diff is not None and twin_diff.low > 0)
                flags.append(("query-only beats gradients at equal compute",
                              what + (f"; on {twin[1]['victim']['name']}: {_fmt(twin_diff)}" if twin_diff else
                                      "; no undefended counterpart"), diff, flagged))
            for e in mine:
                if _query_only(e):
                    continue
                rise = _rise(e)
                if rise is None:
                    continue
                twin = next((u for u in undefended if u["attack"]["name"] == e["attack"]["name"]), None)
                twin_rise = _rise(twin) if twin is not None else None
                flagged = rise[0].low <= 0 and twin_rise is not None and twin_rise[0].low > 0
                flags.append(("the curve stops rising", f"{e['attack']['name']}: {rise[1]}"
                              + (f"; on {twin['victim']['name']}: {twin_rise[0].mean:+.3f} "
                                 f"[{twin_rise[0].low:+.3f}, {twin_rise[0].high:+.3f}]" if twin_rise else
                                 "; no undefended curve to compare"), rise[0], flagged))
            flags.append(("a larger ε does not help", "not measured: no entry at another ε", None, False))
            out.append(Finding(suite, victim, worst, _label(wv, wc), flags))
    return out


def _query_gap(c: float, v: dict, pts: list) -> tuple[Estimate | None, str]:
    """A query-only point minus the strongest gradient point (of the same victim) that spent no
    more compute, paired over instances."""
    rivals = [(hierarchical_bootstrap(strength_values(g)).mean, gc, g) for gc, g in pts
              if not _query_only(g) and gc <= c and g["victim"]["name"] == v["victim"]["name"]]
    if not rivals:
        return None, ""
    _, gc, g = max(rivals, key=lambda r: (r[0], r[1]))  # ties: the one that spent more
    return paired_difference(strength_values(v), strength_values(g)), f"{_label(v, c)} − {_label(g, gc)}"


def _rise(entry: dict) -> tuple[Estimate, str] | None:
    """The last point's strength minus that of the point nearest a tenth of its compute."""
    pts = [(c, v) for c, v in points(entry) if c > 0]
    if len(pts) < 2:
        return None
    last_c, last = pts[-1]
    early_c, early = min(pts[:-1], key=lambda p: abs(p[0] - last_c / 10))
    return (paired_difference(strength_values(last), strength_values(early)),
            f"{_label(last, last_c)} − {_label(early, early_c)}")


def _fmt(est: Estimate | None) -> str:
    return "—" if est is None else f"{est.mean:+.3f} [{est.low:+.3f}, {est.high:+.3f}]"


def markdown(found: list[Finding]) -> list[str]:
    if not found:
        return []
    lines = ["## Adaptive evaluation of the defended victims", "",
             "Worst case over every attack and rung recorded against the victim within 100k vfe, and the signs of "
             "gradient masking, each a paired test over the suite's instances (flagged: the 95 % interval excludes "
             "no effect in the masking direction).", ""]
    for f in found:
        lines += [f"### {f.victim} on {f.suite}", "", f"Worst case: {_fmt(f.worst)} by {f.worst_by}.", "",
                  "| sign | compared | paired difference [95 % CI] | flagged |", "| --- | --- | --- | --- |"]
        lines += [f"| {sign} | {what} | {_fmt(est)} | {'**yes**' if flag else 'no'} |" for sign, what, est, flag in f.flags]
        lines.append("")
    return lines


def section_html(found: list[Finding]) -> str:
    if not found:
        return ""
    parts = ['<h2 id="adaptive">Adaptive evaluation of the defended victims</h2><p>Worst case over every attack and '
             "rung within 100k vfe; the signs of gradient masking, each a paired test over instances.</p>"]
    for f in found:
        rows = "".join(f"<tr><td>{html.escape(s)}</td><td>{html.escape(w)}</td><td class='n'>{html.escape(_fmt(e))}</td>"
                       f"<td>{'<b>yes</b>' if flag else 'no'}</td></tr>" for s, w, e, flag in f.flags)
        parts.append(f"<h3>{html.escape(f.victim)} on {html.escape(f.suite)}</h3><p>Worst case: "
                     f"{html.escape(_fmt(f.worst))} by {html.escape(f.worst_by)}.</p><div class='wrap'><table><thead><tr>"
                     "<th>sign</th><th>compared</th><th>paired difference [95 % CI]</th><th>flagged</th></tr></thead>"
                     f"<tbody>{rows}</tbody></table></div>")
    return "".join(parts)
