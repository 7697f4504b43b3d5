"""The leaderboard's generated pages, from the entries: ``build`` writes the tables, ``publish``
records a grid's results and then draws and writes.

Recording an entry only writes data (:mod:`roadside.leaderboard.record`); the tables and
figures are a separate step that reads it, so that nothing which draws depends on the code
that records, and a table can always be rebuilt from the entries alone.
"""

from __future__ import annotations

import sys
from pathlib import Path

from roadside.files import write_text_atomic
from roadside.leaderboard.doc_numbers import rewrite_docs
from roadside.leaderboard.entries import from_json, read_entries
from roadside.leaderboard.adaptive import findings as adaptive_findings
from roadside.leaderboard.adaptive import markdown as adaptive_markdown
from roadside.leaderboard.adaptive import section_html as adaptive_html
from roadside.leaderboard.compute_axis import AUC_RANGE, suite_curves
from roadside.leaderboard.figures import compute_curves, draw_figures, existing_figures
from roadside.paths import entries_dir as default_entries_dir
from roadside.paths import CHECKOUT, CHECKOUT_LEADERBOARD, leaderboard_dir
from roadside.leaderboard.record import record
from roadside.leaderboard.pages import all_entries_page, entry_page, front_page
from roadside.leaderboard.ranking import board
from roadside.leaderboard.suite_table import suite_csv, suite_frame, suite_markdown
from roadside.leaderboard.table import card_of, csv_frame, frame, markdown, wide_table_html
from roadside.leaderboard.transfers import read_records
from roadside.leaderboard.victims_table import (transfer_csv, transfer_frames, victims_csv, victims_frame,
                                                victims_html, victims_markdown)


def build(entries_dir: Path | None = None, out_dir: Path | None = None, figures: dict | None = None):
    """Write the tables and pages (default: into ``paths.leaderboard_dir()``): LEADERBOARD.md,
    SUITES.md, VICTIMS.md and their CSVs, ``index.html`` and ``site/``; from the checkout's
    shipped entries, also the numbers the README and docs quote (``doc_numbers``). Return
    (the wide table's dataframe, skipped files)."""
    out_dir = leaderboard_dir() if out_dir is None else Path(out_dir)
    entries_dir = default_entries_dir() if entries_dir is None else Path(entries_dir)
    entries, skipped = read_entries(entries_dir)
    everything = entries
    suites = suite_frame(entries)  # mined suites: their own tables, statistics over instances
    victims = victims_frame(entries)  # every suite: the victims' worst cases
    records = read_records(entries_dir.parent / "transfer")
    matrices = transfer_frames(entries, records)
    if entries_dir.resolve() == (CHECKOUT_LEADERBOARD / "entries").resolve():  # the docs quote the shipped entries
        rewrite_docs(CHECKOUT, entries, records, say=lambda what: print(f"rewritten: {what}", file=sys.stderr))
    entries = [e for e in entries if not e.get("suite")]
    df = frame(entries)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / "LEADERBOARD.md", markdown(df))
    write_text_atomic(out_dir / "leaderboard.csv", csv_frame(df).to_csv(index=False) if not df.empty else "")
    write_text_atomic(out_dir / "SUITES.md", suite_markdown(suites))
    write_text_atomic(out_dir / "suites.csv", suite_csv(suites))
    write_text_atomic(out_dir / "victims.csv", victims_csv(victims))
    write_text_atomic(out_dir / "transfer.csv", transfer_csv(matrices))
    ranked = board(everything)
    found = adaptive_findings(ranked.curve_groups, records=records)  # the defended victims' battery, on the suites ranked at compute
    write_text_atomic(out_dir / "VICTIMS.md", victims_markdown(victims, matrices)
                      + "".join(line + "\n" for line in adaptive_markdown(found)))
    curves = {}
    for suite, group in ranked.curve_groups.items():  # a figure per suite ranked at fixed compute
        lines, baseline = suite_curves(group)
        compute_curves(out_dir / "figures" / "suites" / f"{suite}-compute.png", suite, lines, baseline, AUC_RANGE)
        curves[suite] = f"figures/suites/{suite}-compute.png"
    write_text_atomic(out_dir / "index.html", front_page(ranked, victims_html(victims, matrices) + adaptive_html(found), len(everything),
                                                         curves))
    write_site(out_dir / "site", everything, figures or {}, wide_table_html(df))
    return df, skipped


def write_site(site: Path, entries: list[dict], figures: dict, wide_table: str) -> None:
    """A page per entry and the wide table, in ``site/``; a page whose entry is gone is removed."""
    site.mkdir(parents=True, exist_ok=True)
    pages = {"all.html": all_entries_page(wide_table)}
    for e in entries:
        pages[f"{e['id']}.html"] = entry_page(e, figures.get(e["id"], []), e.get("threat_model") or card_of(e))
    for old in site.glob("*.html"):
        if old.name not in pages:
            old.unlink()
    for name, text in pages.items():
        write_text_atomic(site / name, text)


def publish(results: dict, video: bool = True, replace: bool = False) -> list[Path]:
    """Record a grid's results as entries, draw their figures (from what the entries hold),
    rebuild the tables."""
    paths = record(results, replace=replace)
    draw_figures(results, video=video, recorded={p.stem: from_json(p.read_text()) for p in paths})
    build(figures=existing_figures())
    return paths
