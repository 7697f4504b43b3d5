"""The docs' numbers that come from entries are generated (``leaderboard/doc_numbers.py``):
the shipped README and docs are what the shipped entries give, a number edited by hand is
reported stale and rewritten, and a changed entry changes the doc."""

from __future__ import annotations

import json
import shutil

import pytest

from roadside.leaderboard.doc_numbers import (
    KINDS,
    NUMBER,
    TEMPLATE,
    number,
    render,
    rewrite_docs,
    stale_docs,
)
from roadside.leaderboard.entries import read_entries
from roadside.leaderboard.transfers import read_records
from roadside.paths import CHECKOUT, CHECKOUT_LEADERBOARD

# One name of every kind, on the shipped entries: each must give a number (a new kind adds one).
EXAMPLES = {
    "est": "est:35c90218:left:target_distance",
    "clean": "clean:35c90218:left:target_distance:mean:.2f",
    "fit": "fit:0baa2ff8:left:target_distance:2",
    "suite": "suite:613b6990:hijack_score",
    "rate": "rate:62cb62aa:mean:.0%",
    "strength": "strength:a626a235",
    "transfer": "transfer:a626a235:carracing-ppo-rl",
    "compare": "compare:f34947a7:613b6990:hijack_score",
    "significant": "significant:f34947a7:613b6990:hijack_score",
    "kind": "kind:f34947a7:straight",
    "kind-rate": "kind-rate:f34947a7:left",
    "count": "count:f34947a7:all:above:0.4",
    "count-both": "count-both:f34947a7:above:0.4:613b6990:below:0:straight",
    "count-diff": "count-diff:f34947a7:613b6990:all:above:0.2",
    "count-close": "count-close:f34947a7:613b6990:all:0.05",
    "seconds": "seconds:613b6990",
    "cell-seconds": "cell-seconds:613b6990",
    "fit-seconds": "fit-seconds:613b6990",
    "iteration-seconds": "iteration-seconds:613b6990",
    "fit-range": "fit-range:35c90218,3e4db92a",
    "compute": "compute:8ce66e5e@10",
}


@pytest.fixture(scope="module")
def shipped():
    entries, skipped = read_entries(CHECKOUT_LEADERBOARD / "entries")
    assert not skipped, skipped
    return entries, read_records(CHECKOUT_LEADERBOARD / "transfer")


def test_the_shipped_docs_are_what_the_shipped_entries_give(shipped):
    stale = stale_docs(CHECKOUT, *shipped)
    assert not stale, ("numbers in the docs differ from leaderboard/entries (`roadside leaderboard build` "
                       "rewrites them):\n" + "\n".join(f"{p.relative_to(CHECKOUT)}: {what}" for p, what in stale))


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_gives_a_number_and_refuses_a_wrong_argument_count(kind, shipped):
    assert set(EXAMPLES) == set(KINDS)
    text = number(EXAMPLES[kind], *shipped)
    assert text and "nan" not in text and "—" not in text
    with pytest.raises(ValueError, match=f"number '{kind}:x:y:z:w:v:u:t:s'"):
        number(f"{kind}:x:y:z:w:v:u:t:s", *shipped)


def test_a_number_edited_by_hand_is_reported_stale_and_rewritten(tmp_path, shipped):
    readme = (CHECKOUT / "README.md").read_text()
    m = NUMBER.search(readme)
    edited = readme[:m.start("text")] + "999 %" + readme[m.end("text"):]
    (tmp_path / "README.md").write_text(edited)
    assert stale_docs(tmp_path, *shipped) == [(tmp_path / "README.md", f"{m['name']}: '999 %' → {m['text']!r}")]
    assert render(edited, *shipped) == readme
    said = []
    assert rewrite_docs(tmp_path, *shipped, say=said.append) == [tmp_path / "README.md"]
    assert said == [f"README.md: {m['name']}: '999 %' → {m['text']!r}"]  # what a build prints of it
    assert (tmp_path / "README.md").read_text() == readme
    assert rewrite_docs(tmp_path, *shipped, say=said.append) == [] and len(said) == 1  # nothing left to change


def test_a_line_of_a_template_edited_by_hand_is_reported_stale(tmp_path, shipped):
    speed = (CHECKOUT / "docs" / "speed.md").read_text()  # timings: no bootstrap to wait for
    m = TEMPLATE.search(speed)
    at = m.start("text") + next(i for i, c in enumerate(m["text"]) if c.isdigit())  # its first digit
    edited = speed[:at] + str((int(speed[at]) + 1) % 10) + speed[at + 1:]
    line = speed[speed.rindex("\n", 0, at) + 1:speed.index("\n", at)]
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "speed.md").write_text(edited)
    ((path, what),) = stale_docs(tmp_path, *shipped)
    assert path == tmp_path / "docs" / "speed.md" and what.startswith("template: ") and line in what
    assert render(edited, *shipped) == speed


def test_an_unknown_name_or_entry_or_an_unclosed_marker_is_a_clear_error(shipped):
    with pytest.raises(ValueError, match=r"unknown number 'nosuch:613b6990'.* one of .*compare.*suite"):
        render("x <!-- roadside:number nosuch:613b6990 -->1<!-- /roadside:number --> y", *shipped)
    with pytest.raises(ValueError, match="unknown number 'nosuch:1'"):
        render("<!-- roadside:template\n| {nosuch:1} |\n-->\n\n| 1 |\n\n<!-- /roadside:template -->", *shipped)
    with pytest.raises(ValueError, match="'suite:ffffffff:hijack_score'.*no entry matches 'ffffffff'"):
        render("a <!-- roadside:number suite:ffffffff:hijack_score -->1<!-- /roadside:number -->", *shipped)
    with pytest.raises(ValueError, match="no scenario 'nowhere'"):
        number("est:35c90218:nowhere:target_distance", *shipped)
    with pytest.raises(ValueError, match="1 roadside marker"):
        render("a <!-- roadside:number seconds:613b6990 -->1944\n<!-- /roadside:number -->", *shipped)
    with pytest.raises(ValueError, match="cannot hold '--'"):
        render("a <!-- roadside:number seconds:targeted--carracing-ppo-bc--35c90218 -->1<!-- /roadside:number -->",
               *shipped)
    with pytest.raises(ValueError, match="opens its line"):
        render("a\n  <!-- roadside:number seconds:613b6990 -->1944<!-- /roadside:number --> s", *shipped)
    with pytest.raises(ValueError, match="transfer records"):
        number(EXAMPLES["transfer"], shipped[0])


def test_a_changed_entry_changes_the_doc(tmp_path):
    """The numbers are read from the entries: an entry copied with two of its numbers changed
    (and its textures, which reading checks) gives a rewritten doc."""
    name = "targeted--carracing-ppo-bc--35c90218"
    entries_dir = tmp_path / "entries"
    shutil.copytree(CHECKOUT_LEADERBOARD / "entries" / name, entries_dir / name)
    entry = json.loads((CHECKOUT_LEADERBOARD / "entries" / f"{name}.json").read_text())
    doc = ("`targeted` on `left` ends <!-- roadside:number est:35c90218:left:target_distance:mean:.2f -->{td}"
           "<!-- /roadside:number --> from the target; its cells took <!-- roadside:number seconds:35c90218 -->"
           "{s}<!-- /roadside:number --> s.\n")
    (tmp_path / "README.md").write_text(doc.format(td="9.41", s="1405"))
    (entries_dir / f"{name}.json").write_text(json.dumps(entry))
    assert rewrite_docs(tmp_path, read_entries(entries_dir)[0]) == []  # as shipped: up to date

    entry["scenarios"]["left"]["metrics"]["target_distance"]["mean"] = 8.123
    entry["wall_seconds"] = 1500.4
    (entries_dir / f"{name}.json").write_text(json.dumps(entry))
    entries, skipped = read_entries(entries_dir)
    assert not skipped
    assert [p.name for p, _ in stale_docs(tmp_path, entries)] == ["README.md", "README.md"]
    assert rewrite_docs(tmp_path, entries) == [tmp_path / "README.md"]
    assert (tmp_path / "README.md").read_text() == doc.format(td="8.12", s="1500")


def _toy(name: str, scores: list[float], cells: list[float]) -> dict:
    """A suite entry of three instances, one fit and two starts each (a score per start)."""
    return {"id": f"targeted--v--toy-test--{name}", "suite": "toy-test", "wall_seconds": sum(cells),
            "fit_seeds": [0], "eval_seeds": [0, 1],
            "scenarios": {f"toy-test-00{i}": {"per_seed": {"hijack_score": [s, s]}, "wall_seconds": c,
                                              "fit_seconds": [c - 1], "compute": {"iterations": 10.0}}
                          for i, (s, c) in enumerate(zip(scores, cells))}}


def test_counts_shares_and_times_against_hand_computed_values():
    a, b = _toy("aaaaaaaa", [0.6, 0.2, -0.5], [3.0, 3.0, 4.5]), _toy("bbbbbbbb", [0.1, 0.25, -0.4], [2.0, 2.0, 2.0])
    entries = [a, b]
    assert number("count:aaaaaaaa:all:above:0.4", entries) == "1"
    assert number("count:aaaaaaaa:all:below:-0.2", entries) == "1"
    for d, crashes in zip(a["scenarios"].values(), ([1.0, 1.0], [0.0, 1.0], [0.0, 0.0])):
        d["per_seed"]["target_collision"] = crashes
    assert number("count:aaaaaaaa:all:above:0:target_collision", entries) == "2"  # instances with a crash
    assert number("count:aaaaaaaa:all:above:0.5:target_collision", entries) == "1"  # crashing on most starts
    assert number("kind:aaaaaaaa:all", entries) == "0.10"  # (0.6 + 0.2 − 0.5) / 3
    assert number("kind-rate:aaaaaaaa:all:.0%", entries) == "33 %"  # one instance of three at ≥ 0.5
    assert number("kind:bbbbbbbb:all:+.3f", entries) == "−0.017"  # the typographic minus
    c = _toy("cccccccc", [0.0003, -0.0004, -0.0002], [1.0, 1.0, 1.0])  # mean −0.0001
    assert number("kind:cccccccc:all:+.3f", [c]) == "0.000"  # zero as printed: no sign, never "−0.000"
    assert number("kind:cccccccc:all:+.1e", [c]) == "−1.0e−04"  # a sign where a digit shows
    assert number("count-both:aaaaaaaa:above:0.4:bbbbbbbb:below:0.2:all", entries) == "1"
    assert number("count-diff:aaaaaaaa:bbbbbbbb:all:above:0.4", entries) == "1"  # 0.5, −0.05, −0.1
    assert number("count-close:aaaaaaaa:bbbbbbbb:all:0.06", entries) == "1"
    assert number("seconds:aaaaaaaa", entries) == "10"  # 10.5: rounded half to even
    assert number("seconds:aaaaaaaa:toy-test-000,toy-test-001", entries) == "6"
    assert number("cell-seconds:aaaaaaaa", entries) == "3.5"
    assert number("fit-seconds:aaaaaaaa", entries) == "2.5"
    assert number("iteration-seconds:aaaaaaaa:toy-test-002", entries) == "0.35"
    assert number("fit-range:aaaaaaaa,bbbbbbbb", entries) == "1–4"
    assert number("seconds:targeted--v--toy-test--a", entries) == "10"  # an id prefix names it too


def test_a_subset_option_reads_an_entry_on_the_subsets_instances_only(shipped):
    """``carracing-test-15`` as an option reads a full-suite entry on those 15 instances, as
    the subset's table does: the mean of their instance means, computed here by hand."""
    import numpy as np
    from roadside.envs.suites import subset_instances

    entries, _ = shipped
    (full,) = [e for e in entries if e["id"].endswith("--50879535")]  # carracing-test/random, 150 instances
    assert len(full["scenarios"]) == 150
    names = subset_instances("carracing-test-15")
    by_hand = np.mean([np.mean(full["scenarios"][n]["per_seed"]["hijack_score"]) for n in names])
    everywhere = np.mean([np.mean(d["per_seed"]["hijack_score"]) for d in full["scenarios"].values()])
    assert number("kind:50879535:all:.4f:carracing-test-15", entries) == f"{by_hand:.4f}".replace("-", "−")
    assert number("kind:50879535:all:.4f", entries) == f"{everywhere:.4f}".replace("-", "−")
    assert abs(by_hand - everywhere) > 1e-4  # the option changes what is read
    subset_suite = number("suite:50879535:hijack_score:mean:.4f:carracing-test-15", entries)
    assert subset_suite == f"{by_hand:.4f}".replace("-", "−")
    with pytest.raises(ValueError, match="not on 'highway-test-15''s suite 'highway-test'"):
        number("kind:50879535:all:highway-test-15", entries)


def test_an_entry_at_a_rung_reads_that_rung_s_numbers(shipped):
    """``ENTRY@N`` reads the anytime fit's rung at N iterations: its instance means, computed here
    by hand from the stored rungs, and a difference of two rungs of one entry; a memo shared by a
    render keeps a rung's bootstrap apart from the final texture's."""
    import numpy as np

    entries, _ = shipped
    (e,) = [x for x in entries if x["id"].endswith("--6e2b1416")]  # highway-test/targeted-trajectory@300
    def by_hand(k):
        return np.mean([np.mean(next(r for r in d["rungs"] if r["iterations"] == k)["per_seed"]["hijack_score"])
                        for d in e["scenarios"].values()])
    sign = lambda t: t.replace("-", "−")  # noqa: E731
    assert number("kind:6e2b1416@30:all:.4f", entries) == sign(f"{by_hand(30):.4f}")
    assert number("kind:6e2b1416@300:all:.4f", entries) == number("kind:6e2b1416:all:.4f", entries)  # 300: the final
    assert abs(by_hand(30) - by_hand(300)) > 1e-3  # the rung changes what is read
    diff = number("compare:6e2b1416@300:6e2b1416@30:hijack_score:mean:+.4f", entries)
    assert diff == sign(f"{by_hand(300) - by_hand(30):+.4f}")
    memo = {}
    at_10 = number("suite:6e2b1416@10:hijack_score", entries, memo=memo)
    assert number("suite:6e2b1416:hijack_score", entries, memo=memo) != at_10
    with pytest.raises(ValueError, match=r"no rung at 31 iterations .*its rungs: 10, 30, 100, 200, 300"):
        number("suite:6e2b1416@31:hijack_score", entries)
    with pytest.raises(ValueError, match="a positive whole number"):
        number("suite:6e2b1416@x:hijack_score", entries)
