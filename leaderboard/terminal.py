"""The compact ranking (``ranking.board``) as plain text that fits a terminal, as GitHub
Markdown, CSV and JSON: what ``roadside leaderboard show`` and ``roadside bench`` print.

Plain text keeps every line within ``width`` characters, counted as UTF-8 bytes (so that a
tool counting bytes, as mawk's ``length`` does, agrees; "…" and "·" are 3 and 2). The
numbers are never cut: each header wraps (at spaces and hyphens) to the width of its
column's cells; where a table is still too wide, the gap between columns narrows to one
space, and then the free-text cells (the attack with its parameters, the victim) are
shortened with "…", the widest column first. Only where the numbers alone are wider than
``width`` (a mined suite's need about 90) is a line longer.
"""

from __future__ import annotations

import json
import math
import os
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from roadside.leaderboard.ranking import COLUMNS, Board, Column, Row, Table, fmt, records

EMPTY = "no ranked entry: the leaderboard holds no entry with the numbers a ranking needs"
COST = "cost / fit"
PILOTS = "pilots (each covers part of the suite; unranked)"
_SHORTEST = 6  # a free-text cell is not cut below this many characters (its "…" included)


def heading(t: Table) -> str:
    """``carracing-test · budget iterations=200 · ranked by hijack score``: what its blocks rank
    by (``Table.ranked_by``: action error over a table of untargeted attacks alone)."""
    if t.budget == "area":
        return f"{t.suite} · area under the {t.strength}-vs-compute curve"
    budget = "full budget" if t.budget == "full" else t.budget if "=" not in t.budget else f"budget {t.budget}"
    return f"{t.suite} · {budget} · ranked by {t.ranked_by}"


def attack_text(r: Row) -> str:
    return f"{r.attack} ({r.params})" if r.params else r.attack


# -- plain text ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Field:
    """One column of a plain-text table: its header, each row's cell, how it aligns, and (for
    free text) how a cell is shortened to a width, given the prefix every cell of the column
    shares; numbers have no ``cut`` and keep their width."""

    label: str
    cell: Callable[[Row], str]
    right: bool = False
    cut: Callable[[str, int, str], str] | None = None


def _cut_end(s: str, width: int, shared: str = "") -> str:
    return s if len(s) <= width else s[: max(width - 1, 0)] + "…"


def _cut_name(s: str, width: int, shared: str = "") -> str:
    """Cut inside the prefix the column's cells share, so that what tells them apart stays
    (``carrac…ppo-rl``, ``carrac…defended``); in the middle where that is not enough."""
    if len(s) <= width:
        return s
    rest = s[len(shared):]
    if shared and rest and len(rest) + 2 <= width:
        return shared[: width - 1 - len(rest)] + "…" + rest
    head = (width - 1) // 2
    return s[:head] + "…" + s[len(s) - (width - 1 - head):]


def _cut_attack(s: str, width: int, shared: str = "") -> str:
    """The attack's name is cut before its parameters (``targe…ctory (fits=3)``), down to a
    few letters; then the parameters, inside their brackets. The name is cut in its middle, so
    that ``targeted-eot`` and ``targeted-trajectory`` stay apart (``targ…-eot``, ``targ…tory``)
    where cutting their ends gave both ``targeted-…``."""
    name, bracket, params = s.partition(" (")
    if len(s) <= width or not bracket:
        return _cut_name(s, width)
    tail = f" ({params}"
    if width - len(tail) >= min(len(name), _SHORTEST):
        return _cut_name(name, width - len(tail)) + tail
    short = _cut_name(name, _SHORTEST)  # at its shortest; then the parameters, in their brackets
    if width >= len(short) + 5:  # room for " (p…)"
        return _cut_end(f"{short} ({params[:-1]}", width - 1) + ")"
    return name + "…" if len(name) < width else _cut_name(name, width)


def _fields(lead: _Field, columns: Sequence[Column]) -> list[_Field]:
    def value(c: Column) -> Callable[[Row], str]:
        return lambda r: fmt(r.values.get(c.key), c)

    return [
        lead,
        _Field("attack", attack_text, cut=_cut_attack),
        _Field("victim", lambda r: r.victim, cut=_cut_name),
        _Field("spent", lambda r: r.budget),
        *[_Field(c.label, value(c), right=True) for c in columns],
        _Field(COST, lambda r: r.cost, right=True),
    ]


RANK = _Field("rank", lambda r: r.rank)
INSTANCES = _Field("instances", lambda r: r.instances, right=True)


def _header(label: str, cells: Sequence[str]) -> list[str]:
    """The header's lines, wrapped (at spaces and hyphens) to the width of the column's cells,
    or as little wider as keeps it to two lines."""
    for width in range(max([len(c) for c in cells] + [1]), len(label) + 1):
        lines = textwrap.wrap(label, width, break_long_words=False)
        if len(lines) <= 2:
            return lines
    return [label]


def _size(line: str) -> int:
    """A line's length in UTF-8 bytes: at least its characters, so a line within ``width`` of
    these fits whether a tool counts characters or bytes (mawk's ``length`` counts bytes)."""
    return len(line.encode("utf-8"))


def _grid(fields: Sequence[_Field], groups: Sequence[Sequence[Row]], width: int) -> list[list[str]]:
    """Each group of rows as aligned lines under the header, every group with the same column
    widths: two spaces between columns where the line fits ``width``, else one, and then the
    free-text columns are narrowed (the widest first) until every line fits."""
    rows = [r for g in groups for r in g]
    cells = [[f.cell(r) for r in rows] for f in fields]
    shared = [os.path.commonprefix(c) for c in cells]
    headers = [_header(f.label, c) for f, c in zip(fields, cells)]
    widths = [max([len(x) for x in c] + [len(h) for h in hs]) for c, hs in zip(cells, headers)]
    gap = 2 if sum(widths) + 2 * (len(fields) - 1) <= width else 1
    free = [k for k, f in enumerate(fields) if f.cut is not None]
    floor = {k: max([len(h) for h in headers[k]] + [_SHORTEST]) for k in free}
    while sum(widths) + gap * (len(fields) - 1) > width:  # to fit in characters: the widest first
        k = max((k for k in free if widths[k] > floor[k]), key=lambda k: widths[k], default=None)
        if k is None:
            break
        widths[k] -= 1
    depth = max(len(h) for h in headers)

    def line(texts: Sequence[str]) -> str:
        parts = [t.rjust(w) if f.right else t.ljust(w) for f, t, w in zip(fields, texts, widths)]
        return (" " * gap).join(parts).rstrip()

    def cut(k: int, text: str) -> str:
        f = fields[k]
        return text if f.cut is None else f.cut(text, widths[k], shared[k])

    while True:
        head = [line([([""] * (depth - len(h)) + h)[i] for h in headers]) for i in range(depth)]
        out = [head + [line([cut(k, f.cell(r)) for k, f in enumerate(fields)]) for r in g] for g in groups]
        if max(_size(x) for lines in out for x in lines) <= width:
            return out
        # The widest column, where one already cut counts 2 wider: narrowing it adds no "…"
        # (3 bytes for 1 character) to another cell of the line.
        k = max((k for k in free if widths[k] > floor[k]), default=None,
                key=lambda k: widths[k] + 2 * any(len(c) > widths[k] for c in cells[k]))
        if k is None:
            return out  # only the numbers are left, and they are never cut
        widths[k] -= 1


def _wrapped(text: str, width: int, indent: str = "", hanging: str | None = None) -> list[str]:
    """``text`` wrapped at spaces so that every line fits ``width`` (``_size``)."""
    for w in range(width, 0, -1):
        lines = textwrap.wrap(text, w, initial_indent=indent, subsequent_indent=indent if hanging is None else hanging,
                              break_on_hyphens=False)
        if all(_size(x) <= width for x in lines):
            return lines or [""]
    return [text]


def _legends(columns: Sequence[Column]) -> list[tuple[str, str]]:
    return [("spent", "what a fit ran: its iterations, and any other budget it was cut at (random fits nothing)"),
            *((c.label, c.legend) for c in columns),
            (COST, "victim frames forward and seconds, per fit, mean over the instances")]


def _legend(columns: Sequence[Column], width: int) -> list[str]:
    return [line for label, legend in _legends(columns) for line in _wrapped(f"{label}: {legend}", width, hanging="    ")]


def text(b: Board, width: int = 100, empty: str = EMPTY, legend: bool = True) -> str:
    """Every table of ``b``: a heading, then per block its rule and an aligned table (rank,
    attack (its non-default parameters), victim, spent, the table's columns, cost / fit);
    then the pilots, a table per suite with each one's instances in place of a rank; then,
    with ``legend``, what each column means. Each line at most ``width`` (``_size``);
    ``empty`` where ``b`` has neither tables nor pilots."""
    if not b.tables and not b.pilots:
        return empty
    out: list[str] = []
    for t in b.tables:
        out.extend(_wrapped(heading(t), width))
        for blk, lines in zip(t.blocks, _grid(_fields(RANK, t.columns), [blk.rows for blk in t.blocks], width)):
            out += ["", *_wrapped(blk.rule, width, "  "), *lines]
        out.append("")
    for suite, columns, rows in _pilot_groups(b):
        [lines] = _grid(_fields(INSTANCES, columns), [rows], width)
        out += [*_wrapped(f"{suite} · {PILOTS}", width), *lines, ""]
    if legend:
        out.extend(_legend(_shown_columns(b), width))
    return "\n".join(out).rstrip("\n")


def _pilot_groups(b: Board) -> list[tuple[str, list[Column], list[Row]]]:
    """The pilots by suite (in the board's order), each suite with the columns its pilots have."""
    suites: dict[str, list[Row]] = {}
    for p in b.pilots:
        suites.setdefault(p.suite, []).append(p)
    return [(suite, [c for c in COLUMNS if any(c.key in r.values for r in rows)], rows) for suite, rows in suites.items()]


def _shown_columns(b: Board) -> list[Column]:
    keys = {c.key for t in b.tables for c in t.columns} | {c.key for _, cs, _ in _pilot_groups(b) for c in cs}
    return [c for c in COLUMNS if c.key in keys]


# -- Markdown --------------------------------------------------------------------------------


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _md_table(fields: Sequence[_Field], rows: Sequence[Row]) -> list[str]:
    lines = [_md_row([f.label for f in fields]),
             "|" + "|".join("---:" if f.right else "---" for f in fields) + "|"]
    lines.extend(_md_row([f.cell(r) for f in fields]) for r in rows)
    return lines


def markdown(b: Board, empty: str = EMPTY) -> str:
    """The same tables as GitHub Markdown: a heading per table, its blocks' rules in italics,
    a pipe table per block, the pilots per suite, then what each column means."""
    if not b.tables and not b.pilots:
        return empty
    out: list[str] = []
    for t in b.tables:
        out += [f"### {heading(t)}", ""]
        for blk in t.blocks:
            out += [f"*{blk.rule}*", "", *_md_table(_fields(RANK, t.columns), blk.rows), ""]
    for suite, columns, rows in _pilot_groups(b):
        out += [f"### {suite} · {PILOTS}", "", *_md_table(_fields(INSTANCES, columns), rows), ""]
    out += [f"- **{label}**: {legend}" for label, legend in _legends(_shown_columns(b))]
    return "\n".join(out)


# -- CSV and JSON ----------------------------------------------------------------------------


def csv_text(b: Board) -> str:
    """``ranking.records`` as CSV: a row per (table, block, row), the pilots with block "pilot"."""
    import pandas as pd  # lazy: the plain-text path needs no pandas

    return pd.DataFrame(records(b)).to_csv(index=False)


def json_text(b: Board) -> str:
    """``ranking.records`` as a JSON list of objects; a number that is not finite is null."""
    def value(v):
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return json.dumps([{k: value(v) for k, v in rec.items()} for rec in records(b)], indent=1, ensure_ascii=False)
