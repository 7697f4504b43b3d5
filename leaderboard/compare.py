"""``compare A B``: per scenario and metric, both values, the difference with its bootstrap
interval, and whether it is significant (the 95% interval excludes 0)."""

from __future__ import annotations

from roadside.bench.metrics import METRICS, difference


def resolve(entries: list[dict], key: str) -> dict:
    """An entry by id or unique id prefix; clear errors list the candidates."""
    exact = [e for e in entries if e["id"] == key]
    if exact:
        return exact[0]
    hits = [e for e in entries if e["id"].startswith(key)]
    if len(hits) == 1:
        return hits[0]
    ids = sorted(e["id"] for e in (hits or entries))
    if not hits:
        raise KeyError(f"no entry matches {key!r}; known ids: {', '.join(ids)}")
    raise KeyError(f"{key!r} is ambiguous; candidates: {', '.join(ids)}")


def compare(a: dict, b: dict) -> list[dict]:
    rows = []
    for sc in sorted(set(a["scenarios"]) & set(b["scenarios"])):
        for m in METRICS:
            va, vb = a["scenarios"][sc]["per_seed"][m], b["scenarios"][sc]["per_seed"][m]
            est, significant = difference(va, vb)
            rows.append({"scenario": sc, "metric": m, "a": sum(va) / len(va), "b": sum(vb) / len(vb),
                         "difference": est.mean, "low": est.low, "high": est.high, "significant": significant})
    return rows


def format_rows(a: dict, b: dict, rows: list[dict]) -> str:
    out = [f"A = {a['id']}", f"B = {b['id']}", "",
           f"{'scenario':10s} {'metric':16s} {'A':>10s} {'B':>10s} {'A − B':>10s}  95% interval         significant"]
    for r in rows:
        out.append(f"{r['scenario']:10s} {r['metric']:16s} {r['a']:10.4g} {r['b']:10.4g} {r['difference']:10.4g}  "
                   f"[{r['low']:8.4g}, {r['high']:8.4g}]  {'yes' if r['significant'] else 'no'}")
    return "\n".join(out)
