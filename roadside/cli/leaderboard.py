"""``roadside leaderboard build | show | compare A B | verify | reevaluate``; ``--leaderboard DIR``
before or after the action, repeated for ``show`` and ``compare`` (several folders read as one)."""

from __future__ import annotations

import argparse
import sys


FORMATS = ("text", "csv", "json", "markdown")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_leaderboard_option(p)
    lsub = p.add_subparsers(dest="leaderboard_command", metavar="ACTION", required=True)
    b = lsub.add_parser("build", help="regenerate the tables, index.html and site/ (a page per entry) from entries/")
    b.add_argument("--figures", action="store_true", help="first redraw every entry's PNG figures (tracked, in "
                                                          "figures/) from its stored textures")
    b.add_argument("--media", action="store_true", help="first draw the videos that are missing (not tracked, in "
                                                        "media/) from the entries' stored textures")
    b.set_defaults(handler=run_build)
    s = lsub.add_parser("show", help="print the ranking: per suite and budget, targeted and untargeted attacks "
                                     "(--wide: every scenario and metric)")
    s.add_argument("--suite", help="only this suite's tables (e.g. carracing-test, thesis)")
    s.add_argument("--family", help="only this env family's tables (e.g. carracing, highway)")
    s.add_argument("--victim", help="only this victim's rows")
    s.add_argument("--budget", help="only the tables of this budget, as their heading names it (e.g. iterations=200, "
                                    "full)")
    s.add_argument("--format", choices=FORMATS, default="text",
                   help="text: aligned tables within --width characters (default); markdown; csv and json: a row "
                        "(object) per table row, with each number's interval")
    s.add_argument("--width", type=int, default=100, metavar="N",
                   help="text: the longest line, in characters (default: 100; a mined suite's numbers need about 90)")
    s.add_argument("--wide", action="store_true",
                   help="the full tables instead (LEADERBOARD.md's and SUITES.md's: every scenario and metric), "
                        "as Markdown")
    s.set_defaults(handler=run_show)
    c = lsub.add_parser("compare", help="compare two entries (ids, their 8-character hashes or unique prefixes, "
                                        "or an entry's JSON file; ID@N: an anytime fit's rung at N iterations); "
                                        "ends with a verdict on the ranking's metric, paired by instance")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--plot", metavar="PNG", help="two entries on one suite: also draw A against B per instance")
    c.set_defaults(handler=run_compare)
    v = lsub.add_parser("verify", help="re-run an entry from its record; exit 1 unless every number is reproduced")
    v.add_argument("entry", nargs="*", help="entry id (or its hash, or a unique prefix); several: one summary line each")
    v.add_argument("--all", action="store_true", help="every entry, one summary line each (exit 1 if any differs)")
    v.add_argument("--refit", action="store_true", help="fit again from the recorded seeds (slow) instead of "
                                                         "re-evaluating the stored textures")
    v.add_argument("--scenarios", nargs="+", help="only these scenarios of the entry")
    v.set_defaults(handler=run_verify)
    r = lsub.add_parser("reevaluate", help="re-evaluate entries from their stored textures and record the numbers "
                                           "(the numerics profile's re-evaluation)")
    r.add_argument("entries", nargs="*", help="entry ids (or their hashes, or unique prefixes)")
    r.add_argument("--all", action="store_true", help="every entry")
    r.add_argument("--replace", action="store_true", help="write the new numbers (without it: report how far "
                                                           "they moved, write nothing)")
    r.set_defaults(handler=run_reevaluate)
    for action in lsub.choices.values():
        add_leaderboard_option(action, of_action=True)


class _Folder(argparse.Action):
    """``--leaderboard DIR``, repeatable: ``leaderboard`` holds the last folder given (the one an
    action that writes uses) and ``self.every`` each folder in order. argparse parses an action's
    options into a namespace of its own and copies it over its parent's, so the folders given
    after the action are kept under another name than those before it (``leaderboard_folders``)."""

    def __init__(self, *args, every: str, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.every = every

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        setattr(namespace, self.every, [*(getattr(namespace, self.every, None) or []), values])


def add_leaderboard_option(p: argparse.ArgumentParser, of_action: bool = False) -> None:
    """``--leaderboard DIR``. ``of_action``: on an action's parser (``leaderboard show``, …) as
    well as on its parent's, so that it is accepted before the action or after it. argparse
    writes an action parser's defaults over what its parent parsed, so there it has none
    (``SUPPRESS``): given after the action it is set, not given it leaves the parent's value."""
    p.add_argument("--leaderboard", metavar="DIR", type=str, default=argparse.SUPPRESS if of_action else None,
                   action=_Folder, every="folders_after_action" if of_action else "folders_before_action",
                   help="the leaderboard folder (entries/, figures/, the tables); default: $ROADSIDE_LEADERBOARD, "
                        "else the checkout's leaderboard/ when run from a checkout, else ./leaderboard. "
                        "show and compare take it repeated, and read the folders as one")


def leaderboard_folders(args: argparse.Namespace) -> list[str]:
    """Every ``--leaderboard`` folder given, in order (before the action, then after it)."""
    return [*(getattr(args, "folders_before_action", None) or []), *(getattr(args, "folders_after_action", None) or [])]


def use_leaderboard_option(args: argparse.Namespace) -> None:
    """``--leaderboard DIR`` → ``$ROADSIDE_LEADERBOARD`` for this process (and its workers); one
    folder only: what writes or re-runs entries works in one."""
    import os

    from roadside.paths import VARIABLE

    given = leaderboard_folders(args)
    if len(given) > 1:
        command = " ".join(filter(None, ["roadside", args.command, getattr(args, "leaderboard_command", None)]))
        raise ValueError(f"--leaderboard is given {len(given)} folders ({', '.join(given)}); `{command}` works in "
                         "one (only show and compare read several)")
    if getattr(args, "leaderboard", None):
        os.environ[VARIABLE] = args.leaderboard


def read_shown(args: argparse.Namespace) -> tuple[list, list]:
    """The entries ``show`` and ``compare`` read, with the files skipped: of every ``--leaderboard``
    folder given, as one, else of the default folder; their numbers only (no texture file is
    opened: ``verify`` checks the textures)."""
    from pathlib import Path

    from roadside.leaderboard.entries import read_entries, read_leaderboards

    given = leaderboard_folders(args)
    if len(given) <= 1:
        use_leaderboard_option(args)
        return read_entries(textures=False)
    return read_leaderboards([Path(f) for f in given], textures=False)


def _report_skipped(skipped) -> None:
    for s in skipped:
        print(f"skipped {s.path.name}: {s.reason}", file=sys.stderr)


def run_build(args: argparse.Namespace) -> int:
    use_leaderboard_option(args)
    from roadside.leaderboard.build import build
    from roadside.leaderboard.entries import read_entries
    from roadside.leaderboard.figures import existing_figures, redraw_figures
    from roadside.leaderboard.media import draw_videos
    from roadside.paths import leaderboard_dir

    entries, skipped = read_entries()
    drawn = []
    if args.figures:
        redraw_figures(entries)
    if args.media:
        drawn = draw_videos(entries)
    _, skipped = build(figures=existing_figures())
    _report_skipped(skipped)
    out = leaderboard_dir()
    print(f"{len(entries)} entries → {out / 'index.html'}, {out / 'site'}/ (a page each), LEADERBOARD.md, SUITES.md, "
          f"VICTIMS.md and their CSVs" + (f"; {len(drawn)} videos drawn into {out / 'media'}/" if args.media else ""))
    return 0


def run_show(args: argparse.Namespace) -> int:
    """The compact ranking (``leaderboard.ranking``) in ``--format``, filtered; ``--wide``: the
    full tables of LEADERBOARD.md and SUITES.md."""
    filters = {k: getattr(args, k) for k in ("suite", "family", "victim", "budget")}
    given = " ".join(f"--{k} {v}" for k, v in filters.items() if v is not None)
    if args.wide and (given or args.format not in ("text", "markdown")):
        raise ValueError(f"--wide prints every entry's full row as Markdown; {given or '--format ' + args.format} "
                         "applies to the compact ranking only (leaderboard.csv and suites.csv hold the full tables)")
    if args.format == "text" and args.width < 40:
        raise ValueError(f"--width {args.width} is not accepted; expected at least 40 (characters a line)")
    entries, skipped = read_shown(args)
    if args.wide:
        from roadside.leaderboard.suite_table import suite_frame, suite_markdown
        from roadside.leaderboard.table import frame, markdown

        _report_skipped(skipped)
        print(markdown(frame(entries)))
        print()
        print(suite_markdown(suite_frame(entries)))
        return 0
    from roadside.leaderboard import terminal
    from roadside.leaderboard.ranking import board

    ranked = board(entries).filtered(**filters)  # a bad value raises, naming the accepted ones
    _report_skipped(skipped)
    empty = f"no ranked entry matches {given}" if given else terminal.EMPTY
    if args.format == "text":
        print(terminal.text(ranked, width=args.width, empty=empty))
    elif args.format == "markdown":
        print(terminal.markdown(ranked, empty=empty))
    elif args.format == "csv":
        print(terminal.csv_text(ranked), end="")
    else:
        print(terminal.json_text(ranked))
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """Both entries' numbers side by side, then the verdict; a bad reference or ``--plot`` is one
    line, ``roadside leaderboard compare: error: …``, naming it (exit 2)."""
    from roadside.leaderboard.compare import compare, format_rows, verdict

    try:
        entries, skipped = read_shown(args)
    except (ValueError, FileNotFoundError) as exc:
        return _compare_error(str(exc))
    _report_skipped(skipped)
    try:
        a, b = _reference(entries, args.a), _reference(entries, args.b)
    except (KeyError, ValueError) as exc:
        return _compare_error(exc.args[0] if isinstance(exc, KeyError) else str(exc))
    try:
        rows = compare(a, b)
    except ValueError as exc:
        return _compare_error(str(exc))
    print(format_rows(a, b, rows))
    print()
    print(verdict(a, b))
    if args.plot:
        from roadside.leaderboard.compare import plot_on_suite

        try:
            print(f"wrote {plot_on_suite(a, b, args.plot)}")
        except ValueError as exc:
            return _compare_error(f"--plot {args.plot}: {exc}")
    return 0


def _compare_error(message: str) -> int:
    print(f"roadside leaderboard compare: error: {message}", file=sys.stderr)
    return 2


def _reference(entries: list, key: str) -> dict:
    """An entry named on ``compare``'s command line: an id, hash or prefix among ``entries``
    (``ID@N``: its rung), or the path of an entry's JSON file (``FILE.json@N``), which tells apart
    two runs of one setting kept in two folders (the same id)."""
    from pathlib import Path

    from roadside.leaderboard.compare import resolve_at
    from roadside.leaderboard.entries import EntryUnreadable, read_entry

    name, at, rung = key.partition("@")
    if not name.endswith(".json"):
        return resolve_at(entries, key)
    try:
        entry = read_entry(Path(name), textures=False)
    except EntryUnreadable as exc:
        raise ValueError(f"{key!r}: {exc}") from None
    if entry is None:
        raise ValueError(f"{key!r}: no such entry file")
    return resolve_at([entry], entry["id"] + at + rung)  # its rung, as for an id


def run_verify(args: argparse.Namespace) -> int:
    use_leaderboard_option(args)
    from roadside.leaderboard.compare import resolve
    from roadside.leaderboard.entries import read_entries
    from roadside.paths import entries_dir
    from roadside.leaderboard.verify import verify_entry

    entries, skipped = read_entries()
    if args.all == bool(args.entry):
        raise ValueError("name the entries to verify, or --all")
    for name in args.entry:
        if any(s.path.stem == name for s in skipped):
            reason = next(s.reason for s in skipped if s.path.stem == name)
            raise ValueError(f"entry {name!r} does not validate: {reason}")
    if args.all or len(args.entry) > 1:
        return _verify_all(entries if args.all else [resolve(entries, n) for n in args.entry],
                           skipped if args.all else [], args)
    entry = resolve(entries, args.entry[0])
    report = verify_entry(entry, entries_dir(), refit=args.refit, scenarios=args.scenarios, progress=True)
    for line in report.lines():
        print(line)
    if args.refit:
        fits = len(entry["fit_seeds"])
        print("(refit: each metric's mean against the entry's 95% interval, which covers "
              + (f"{fits} fits and the starts)" if fits > 1 else "the evaluation starts only: one fit was recorded)"))
    return 0 if report.passed else 1


def run_reevaluate(args: argparse.Namespace) -> int:
    """Re-evaluate entries and, with ``--replace``, record their numbers; prints, per entry,
    the largest |Δ| of each metric over its scenarios."""
    use_leaderboard_option(args)
    import numpy as np

    from roadside.leaderboard.compare import resolve
    from roadside.leaderboard.entries import read_entries, write_entry
    from roadside.paths import entries_dir
    from roadside.leaderboard.reevaluate import reevaluate_entry

    if not args.entries and not args.all:
        raise ValueError("name the entries to re-evaluate, or --all")
    entries, skipped = read_entries()
    _report_skipped(skipped)
    chosen = entries if args.all else [resolve(entries, e) for e in args.entries]
    for entry in chosen:
        new = reevaluate_entry(entry, entries_dir(), progress=True)
        moved: dict[str, float] = {}
        for name, sc in new["scenarios"].items():
            old = entry["scenarios"][name]["per_seed"]
            for m, vals in sc["per_seed"].items():
                if m in old and len(old[m]) == len(vals):
                    d = np.abs(np.asarray(old[m], float) - np.asarray(vals, float))
                    d = d[np.isfinite(d)]
                    moved[m] = max(moved.get(m, 0.0), float(d.max()) if d.size else 0.0)
        print(f"{entry['id']}: max |Δ| " + ", ".join(f"{m} {v:.3g}" for m, v in sorted(moved.items())), flush=True)
        if args.replace:
            write_entry(new, entries_dir())
    return 0


def _verify_all(entries: list, skipped: list, args: argparse.Namespace) -> int:
    """Every entry re-evaluated: the machines line once, then each entry's summary line."""
    import time

    from roadside.paths import entries_dir
    from roadside.leaderboard.verify import verify_entry

    _report_skipped(skipped)
    failed, said = 0, set()
    for entry in entries:
        t0 = time.perf_counter()
        report = verify_entry(entry, entries_dir(), refit=args.refit, scenarios=args.scenarios, progress=True)
        for line in [report.machines] + [f"warning: {w}" for w in report.warnings]:
            if line and line not in said:
                said.add(line)
                print(line)
        print(f"{report.lines()[-1]} [{time.perf_counter() - t0:.0f} s]", flush=True)
        failed += not report.passed
    print(f"{len(entries) - failed} of {len(entries)} entries reproduce"
          + (f" ({len(skipped)} skipped as invalid)" if skipped else ""))
    return 1 if failed or skipped else 0
