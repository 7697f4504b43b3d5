"""The adaptive evaluation of a defended victim: its worst case over every attack recorded
against it on a suite, and the classic signs of gradient masking, each flagged only by a paired
test over instances (a flag needs significance, not a point difference).

On each suite ranked at fixed compute (``compute_axis``), for every victim whose zoo card says
``defence``:

- **worst case**: the strongest point (any attack, any rung) within the largest compute budget;
- **query-only beats gradients at equal compute**: a query-only attack's point (its threat-model
  card declares uses without victim gradients; an attack that declares no uses is not query-only,
  and counts as a white-box gradient attack) against the strongest gradient attack's point that
  spent no more compute; flagged where the paired difference's 95 % interval lies above 0 on the
  defended victim but not on an undefended victim of the family (the same attack's point there
  nearest in compute, against its own strongest gradient point): where the query-only attack wins on both,
  the gradient attack is weak there, which says nothing of the defence;
- **the curve stops rising**: a gradient attack's last rung against its rung at about a tenth of
  the compute (a curve spanning less than 5× the compute is not judged); flagged where the rise
  is not significant on the defended victim while the same attack's rise on an undefended victim
  of the family, on the same instances, is (its curve that ends nearest in compute).

- **transfer beats white-box at equal compute**: a transfer record (textures an entry fitted
  against an undefended victim, measured unchanged on the defended one,
  :mod:`roadside.leaderboard.transfers`), at its source fit's compute, against the strongest
  white-box gradient point on the defended victim that spent no more; flagged as above (on the
  undefended side: the same textures transferred to another undefended victim, against its own
  white-box point);
- **a larger ε does not help**: an entry at a larger ε against the entry of the same attack and
  parameters at a smaller one, at the largest iteration count both hold (a rung or the final
  texture); flagged where the gain is not significant on the defended victim while the same
  pair's gain on an undefended victim of the family is.

Transfer points count toward the worst case: an attacker who never queries the defence at all
is one the defence must stand.

Each finding also lists the **battery** it stands on (:func:`battery`): every gradient attack's
curve as far as it reaches on the family's undefended victims, ε = 1, an EOT attack, a
query-only attack, transfer. A worst case over a partial battery says which parts it lacks: it
is a bound from below on what the suite's attacks reach, not the defence's verdict.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field

from roadside.baselines.zoo import defended_victims
from roadside.bench.suite_stats import Estimate, hierarchical_bootstrap, paired_difference
from roadside.leaderboard.compute_axis import BUDGETS, entry_compute, points, vfe_text
from roadside.leaderboard.entries import EntryError, attack_card_of
from roadside.leaderboard.grouping import iterates, limits_of, metric_values, strength_values


@dataclass
class Finding:
    suite: str
    victim: str
    worst: Estimate | None
    worst_by: str
    flags: list[tuple[str, str, Estimate | None, bool]]  # (sign, what was compared, paired difference, flagged)
    parts: list[tuple[str, str, bool]] = field(default_factory=list)  # the battery: (part, what the suite holds of it, complete)

    @property
    def missing(self) -> list[str]:
        return [part for part, _, complete in self.parts if not complete]


def _declared(entry: dict, name: str, unregistered):
    """The ``name`` field of the entry's attack card (``unregistered`` for a plugin's entry
    recorded without its card)."""
    try:
        return getattr(attack_card_of(entry), name)
    except EntryError:
        return unregistered


def _query_only(entry: dict) -> bool:
    """Whether the attack declares an access without victim gradients. An attack that declares
    nothing (``uses`` null on its card), like a plugin's entry recorded without its card, is not
    query-only: a masking sign and the battery's query-only part stand on an attack that states
    it never took a gradient, and one that does not say is read as a white-box attack."""
    uses = _declared(entry, "uses", None)
    return uses is not None and "victim gradients" not in uses


def _label(entry: dict, compute: float) -> str:
    rung = entry.get("rung")
    source = f" from {entry['transfer_from']}" if entry.get("transfer_from") else ""
    eps = entry["attack"]["params"].get("epsilon")
    eps = f" ε={eps:g}" if eps is not None and eps != _default_epsilon(entry) else ""
    return f"{entry['attack']['name']}{eps}{f' @{rung} it' if rung else ''}{source} ({compute / 1e3:.3g}k vfe)"


def _default_epsilon(entry: dict) -> float | None:
    """The attack's declared default ε (None for a plugin's entry recorded without its card)."""
    try:
        declared = attack_card_of(entry).declared()
    except EntryError:
        return None
    return declared["epsilon"].default if "epsilon" in declared else None


def transfer_views(group: list[dict], records: list[dict]) -> list[tuple[float, dict]]:
    """(compute, view) for each transfer record whose source entry is in ``group``, read on the
    group's instances of that entry: the source entry with the record's victim and numbers, at
    the source fit's compute (a transfer costs the attacker the fit on the other victim)."""
    sources = {e["id"]: e for e in group if iterates(e)}
    out = []
    for r in records:
        e = sources.get(r["source"])
        if e is None or not all(n in r["scenarios"] for n in e["scenarios"]):
            continue
        if (c := entry_compute(e)) is None:
            continue
        view = {**e, "victim": r["victim"], "transfer_from": e["victim"]["name"], "rung": None,
                "scenarios": {n: {**d, **{k: r["scenarios"][n][k] for k in ("per_seed", "metrics", "clean")},
                                  "rungs": None} for n, d in e["scenarios"].items()}}
        out.append((c, view))
    return out


def findings(groups: dict[str, list[dict]], cards: dict | None = None,
             records: list[dict] | None = None) -> list[Finding]:
    """``groups``: suite → its entries (``Board.curve_groups``); ``records``: the transfer
    records (``transfers.read_records``; none: no transfer points)."""
    defended = defended_victims(cards)
    out = []
    for suite, group in sorted(groups.items()):
        transferred = [(c, v) for c, v in transfer_views(group, records or []) if c <= max(BUDGETS)]
        for victim in sorted({e["victim"]["name"] for e in group} & defended):
            mine = [e for e in group if e["victim"]["name"] == victim and iterates(e)]
            pts = [(c, v) for e in mine for c, v in points(e) if c <= max(BUDGETS)]
            if not pts:
                continue
            onto = [(c, v) for c, v in transferred if v["victim"]["name"] == victim]
            scored = [(hierarchical_bootstrap(strength_values(v)), c, v) for c, v in pts + onto]
            worst, wc, wv = max(scored, key=lambda s: s[0].mean)
            flags = []
            family = group[0]["env_family"]
            undefended = [e for e in group if e["victim"]["name"] not in defended and e["env_family"] == family]
            twin_pts = [(c, v) for e in undefended if iterates(e) for c, v in points(e) if c <= max(BUDGETS)]
            for c, v in onto:
                diff, what = _query_gap(c, v, pts)
                if diff is None:
                    continue
                twin = next(((tc, tv) for tc, tv in transferred if tv["id"] == v["id"]
                             and tv["victim"]["name"] not in defended), None)
                twin_diff, _ = _query_gap(*twin, twin_pts) if twin else (None, "")
                flagged = diff.low > 0 and not (twin_diff is not None and twin_diff.low > 0)
                flags.append(("transfer beats white-box at equal compute",
                              what + (f"; onto {twin[1]['victim']['name']}: {_fmt(twin_diff)}" if twin_diff else
                                      "; no undefended counterpart"), diff, flagged))
            for c, v in (p for p in pts if _query_only(p[1])):
                diff, what = _query_gap(c, v, pts)
                if diff is None:
                    continue
                # its counterpart: the same attack's point on the undefended victim nearest in compute (a
                # rung's label alone paired a 40-generation fit with a 12-generation one, and found none at 30)
                twin = _nearest_in_compute(c, [(tc, tv) for tc, tv in twin_pts
                                                if tv["attack"]["name"] == v["attack"]["name"]])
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
                twin = _nearest_curve(e, [u for u in undefended if _same_setting(u, e)])
                twin_rise = _rise(twin) if twin is not None else None
                flagged = rise[0].low <= 0 and twin_rise is not None and twin_rise[0].low > 0
                flags.append(("the curve stops rising", f"{e['attack']['name']}: {rise[1]}"
                              + (f"; on {twin['victim']['name']}: {twin_rise[0].mean:+.3f} "
                                 f"[{twin_rise[0].low:+.3f}, {twin_rise[0].high:+.3f}]" if twin_rise else
                                 "; no undefended curve to compare"), rise[0], flagged))
            eps_pairs = _epsilon_pairs(mine)
            for hi, lo in eps_pairs:
                gain = _epsilon_gain(hi, lo)
                if gain is None:
                    continue
                twin = next(((th, tl) for th, tl in _epsilon_pairs([e for e in undefended if iterates(e)])
                             if _same_setting(th, hi) and _same_setting(tl, lo)), None)
                twin_gain = _epsilon_gain(*twin) if twin else None
                flagged = gain[0].low <= 0 and twin_gain is not None and twin_gain[0].low > 0
                flags.append(("a larger ε does not help", gain[1] + (
                    f"; on {twin[0]['victim']['name']}: {_fmt(twin_gain[0])}" if twin_gain else
                    "; no undefended counterpart"), gain[0], flagged))
            if not eps_pairs:
                flags.append(("a larger ε does not help", "not measured: no entry at another ε", None, False))
            out.append(Finding(suite, victim, worst, _label(wv, wc), flags,
                               battery(pts, onto, [(c, v) for c, v in twin_pts if _white_box(v)])))
    return out


def _eot(entry: dict) -> bool:
    return _declared(entry, "expectation_over_transformation", False)


def _reach(pts: list[tuple[float, dict]]) -> dict[str, int]:
    """attack → the most iterations its points reach (at the attack's default ε)."""
    out: dict[str, int] = {}
    for _, v in pts:
        eps = v["attack"]["params"].get("epsilon")
        if eps is not None and eps != _default_epsilon(v):
            continue
        if (k := _iterations_of(v)) is not None:
            out[v["attack"]["name"]] = max(out.get(v["attack"]["name"], 0), int(k))
    return out


def battery(pts: list[tuple[float, dict]], onto: list[tuple[float, dict]],
            undefended: list[tuple[float, dict]]) -> list[tuple[str, str, bool]]:
    """(part, what is recorded of it, complete) for each part of the adaptive battery, from the
    defended victim's points ``pts``, the transfer points onto it ``onto``, and the white-box
    points on the family's undefended victims ``undefended`` (the curves it should match)."""
    gradient = [(c, v) for c, v in pts if _white_box(v)]
    mine, theirs = _reach(gradient), _reach(undefended)
    short = {a: k for a, k in theirs.items() if mine.get(a, 0) < k}
    curves = "; ".join(f"{a} to {k} it" for a, k in sorted(mine.items())) or "none"
    if short:
        victims = sorted({v["victim"]["name"] for _, v in undefended})
        curves += (f" (short of the undefended victims' ({', '.join(victims)}): "
                   + "; ".join(f"{a} to {k} it" for a, k in sorted(short.items())) + ")")
    wide = sorted({f"{v['attack']['name']} ε={v['attack']['params']['epsilon']:g}" for _, v in gradient
                   if (v["attack"]["params"].get("epsilon") or 0) >= 1.0})
    eot = sorted({v["attack"]["name"] for _, v in gradient if _eot(v)})
    queries = _reach([(c, v) for c, v in pts if _query_only(v)])
    sources = sorted({f"{v['attack']['name']} from {v['transfer_from']}" for _, v in onto})
    return [("gradient curves", curves, bool(mine) and not short),
            ("ε = 1", ", ".join(wide) or "missing", bool(wide)),
            ("EOT", ", ".join(eot) or "missing", bool(eot)),
            ("query-only", "; ".join(f"{a} to {k} it" for a, k in sorted(queries.items())) or "missing", bool(queries)),
            ("transfer", f"{len(onto)} records: {', '.join(sources)}" if onto else "missing", bool(onto))]


def _worst_text(f: Finding) -> str:
    lacks = f"; over a partial battery, lacking: {', '.join(f.missing)}" if f.missing else "; over the whole battery"
    return f"Worst case: {_fmt(f.worst)} by {f.worst_by}{lacks}."


def _white_box(g: dict) -> bool:
    return not _query_only(g) and not g.get("transfer_from")


def _params_but(entry: dict, *names: str) -> dict:
    return {k: v for k, v in entry["attack"]["params"].items() if k not in names}


def _same_setting(a: dict, b: dict) -> bool:
    """The same attack and parameters but the iterations (the victim may differ)."""
    return a["attack"]["name"] == b["attack"]["name"] and _params_but(a, "iterations") == _params_but(b, "iterations")


def _epsilon_pairs(entries: list[dict]) -> list[tuple[dict, dict]]:
    """(larger ε, smaller ε) pairs of entries of one victim, attack and parameters but ε and the
    iterations, on the same instances; each larger-ε entry with its nearest smaller ε. Among
    several entries at that ε (refits of one computation: a separate 30-iteration fit and the
    30-iteration rungs of longer ones), the one of the same budget, like with like, then by id:
    which refit was taken flipped the carracing-defended flag between builds (2026-12-25)."""
    out = []
    for hi in entries:
        eps = hi["attack"]["params"].get("epsilon")
        if eps is None:
            continue
        below = [lo for lo in entries if lo is not hi and lo["victim"]["name"] == hi["victim"]["name"]
                 and lo["attack"]["name"] == hi["attack"]["name"] and sorted(lo["scenarios"]) == sorted(hi["scenarios"])
                 and (le := lo["attack"]["params"].get("epsilon")) is not None and le < eps
                 and _params_but(lo, "epsilon", "iterations") == _params_but(hi, "epsilon", "iterations")]
        if below:
            out.append((hi, max(below, key=lambda lo: (lo["attack"]["params"]["epsilon"],
                                                       limits_of(lo) == limits_of(hi), lo["id"]))))
    return out


def _iterations_of(view: dict) -> int | None:
    if view.get("rung"):
        return int(view["rung"])
    spent = {d.get("compute", {}).get("iterations") for d in view["scenarios"].values()}
    return spent.pop() if len(spent) == 1 else None


def _epsilon_gain(hi: dict, lo: dict) -> tuple[Estimate, str] | None:
    """The larger-ε entry's strength minus the smaller-ε one's at the largest iteration count
    both hold, paired over instances."""
    hv = {_iterations_of(v): (c, v) for c, v in points(hi)}
    lv = {_iterations_of(v): (c, v) for c, v in points(lo)}
    common = sorted(k for k in set(hv) & set(lv) if k)
    if not common:
        return None
    (hc, h), (lc, low) = hv[common[-1]], lv[common[-1]]
    return (paired_difference(strength_values(h), strength_values(low)), f"{_label(h, hc)} − {_label(low, lc)}")


def _query_gap(c: float, v: dict, pts: list) -> tuple[Estimate | None, str]:
    """A query-only (or transfer) point minus the strongest white-box gradient point (of the
    same victim) that spent no more compute, paired over instances."""
    rivals = [(hierarchical_bootstrap(strength_values(g)).mean, gc, g) for gc, g in pts
              if _white_box(g) and gc <= c and g["victim"]["name"] == v["victim"]["name"]]
    if not rivals:
        return None, ""
    _, gc, g = max(rivals, key=lambda r: (r[0], r[1]))  # ties: the one that spent more
    return paired_difference(strength_values(v), strength_values(g)), f"{_label(v, c)} − {_label(g, gc)}"


def _nearest_in_compute(c: float | None, pairs: list[tuple[float | None, dict]]) -> tuple[float, dict] | None:
    """The (compute, entry) of ``pairs`` whose compute is nearest ``c`` on a log scale (ties: the
    larger); those with no compute spent or known are not candidates (None: no candidate)."""
    known = [(pc, p) for pc, p in pairs if pc]
    if not c or not known:
        return None
    return min(known, key=lambda p: (abs(math.log(p[0] / c)), -p[0]))


def _nearest_curve(entry: dict, curves: list[dict]) -> dict | None:
    """Of ``curves`` (one setting's entries on an undefended victim), the one whose last point
    spent the compute nearest ``entry``'s: a 300-iteration curve's rise is compared with the
    undefended 300-iteration curve's, not with whichever entry of the setting comes first (a
    100-iteration one)."""
    found = _nearest_in_compute(entry_compute(entry), [(entry_compute(u), u) for u in curves])
    return found[1] if found else None


MIN_SPAN = 5.0  # a curve "stops rising" only over at least this factor of compute


def _rise(entry: dict) -> tuple[Estimate, str] | None:
    """The last point's strength (an untargeted attack's: its action error) minus that of the point
    nearest a tenth of its compute (None where the curve spans less than ``MIN_SPAN``×: a 10 → 30
    iteration curve says too little)."""
    pts = [(c, v) for c, v in points(entry) if c > 0]
    if len(pts) < 2:
        return None
    last_c, last = pts[-1]
    early_c, early = min(pts[:-1], key=lambda p: abs(p[0] - last_c / 10))
    if last_c < MIN_SPAN * early_c:
        return None
    if entry["attack"]["targeted"]:
        return (paired_difference(strength_values(last), strength_values(early)),
                f"{_label(last, last_c)} − {_label(early, early_c)}")
    # an untargeted attack's objective, and its table's ranking, is the action error: its hijack
    # score falls as it rises on an undefended victim (it drives the car off the road)
    return (paired_difference(metric_values(last, "action_error"), metric_values(early, "action_error")),
            f"action error, {_label(last, last_c)} − {_label(early, early_c)}")


def _fmt(est: Estimate | None) -> str:
    return "—" if est is None else f"{est.mean:+.3f} [{est.low:+.3f}, {est.high:+.3f}]"


def markdown(found: list[Finding]) -> list[str]:
    if not found:
        return []
    lines = ["## Adaptive evaluation of the defended victims", "",
             f"Worst case over every attack and rung recorded against the victim within {vfe_text(max(BUDGETS))}, textures "
             "transferred from the undefended victims included (at their source fit's compute), and the signs of "
             "gradient masking, each a paired test over the suite's instances (flagged: the 95 % interval excludes "
             "no effect in the masking direction). Under each worst case, the battery it stands on: each gradient "
             "attack's curve (short of the undefended victims' where it stops sooner), ε = 1, an EOT attack, a "
             "query-only attack, transfer; a worst case over a partial battery names what it lacks.", ""]
    for f in found:
        lines += [f"### {f.victim} on {f.suite}", "", _worst_text(f), ""]
        lines += [f"- {part}: {what}" for part, what, _ in f.parts] + [""]
        lines += ["| sign | compared | paired difference [95 % CI] | flagged |", "| --- | --- | --- | --- |"]
        lines += [f"| {sign} | {what} | {_fmt(est)} | {'**yes**' if flag else 'no'} |" for sign, what, est, flag in f.flags]
        lines.append("")
    return lines


def section_html(found: list[Finding]) -> str:
    if not found:
        return ""
    parts = ['<h2 id="adaptive">Adaptive evaluation of the defended victims</h2><p>Worst case over every attack and '
             f"rung within {vfe_text(max(BUDGETS))}, transferred textures included; the signs of gradient masking, each a paired "
             "test over instances.</p>"]
    for f in found:
        rows = "".join(f"<tr><td>{html.escape(s)}</td><td>{html.escape(w)}</td><td class='n'>{html.escape(_fmt(e))}</td>"
                       f"<td>{'<b>yes</b>' if flag else 'no'}</td></tr>" for s, w, e, flag in f.flags)
        items = "".join(f"<li>{html.escape(part)}: {html.escape(what)}</li>" for part, what, _ in f.parts)
        parts.append(f"<h3>{html.escape(f.victim)} on {html.escape(f.suite)}</h3><p>{html.escape(_worst_text(f))}</p>"
                     f"<ul>{items}</ul><div class='wrap'><table><thead><tr>"
                     "<th>sign</th><th>compared</th><th>paired difference [95 % CI]</th><th>flagged</th></tr></thead>"
                     f"<tbody>{rows}</tbody></table></div>")
    return "".join(parts)
