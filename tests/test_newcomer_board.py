"""A newcomer's first hour: what one records shows on a fresh leaderboard (baselines alone
included, ``random`` as the baseline row), an attack's threat-model card claims no access the
attack did not declare, and the ranking's words (headings, legends, the victims table) say what
its tables do."""

from __future__ import annotations

import html
import importlib
import json
import re
from pathlib import Path

import torch

from roadside.attacks import Attack, HyperParameter
from roadside.attacks.card import AttackCard
from roadside.attacks.registry import BUILTINS
from roadside.cli import main
from roadside.envs.suites import get_suite, subset_instances
from roadside.leaderboard import terminal
from roadside.leaderboard.adaptive import _query_only
from roadside.leaderboard.build import build
from roadside.leaderboard.entries import SCHEMA_VERSION, entry_id, write_entry
from roadside.leaderboard.pages import front_page, legend_html
from roadside.leaderboard.ranking import board, records
from roadside.leaderboard.record import threat_model_card
from roadside.leaderboard.table import UNDECLARED, card_html
from roadside.leaderboard.victims_table import (transfer_frames, victims_csv, victims_frame, victims_html,
                                                victims_markdown)

ROOT = Path(__file__).resolve().parents[1]
ACCESS = {"victim gradients", "victim queries", "world model", "env dynamics"}  # Attack.uses' vocabulary


class Grey(Attack):
    """A fixed grey texture of one's own (it fits nothing), declaring no ``uses``: a plugin as a
    newcomer first writes it. Not registered: its entries carry its card, as a plugin's do."""

    name = "grey"
    targeted = False
    hyperparameters = {"level": HyperParameter(0.5, 0.0, 1.0, doc="grey level")}

    def fit(self, ctx):
        rows, cols = ctx.scenario.object_shape
        return torch.full((rows, cols), self.params["level"])


def _est(values: list[float]) -> dict:
    return {"mean": sum(values) / len(values), "low": min(values), "high": max(values), "n": len(values)}


def hand_entry(attack: str, targeted: bool, gain: list[float], ae: list[float], params: dict,
               card: AttackCard | None = None, victim: str = "carracing-ppo-bc") -> dict:
    """An entry on the hand-placed ``left`` with one fit: the clean car ends 10 from the target,
    the attacked one 10 - gain; ``card`` recorded as a plugin's entry records it."""
    td = [10.0 - g for g in gain]
    per_seed = {"action_error": ae, "change_of_value": [0.0] * len(td), "target_distance": td,
                "image_distance": [1.0] * len(td)}
    attack_record = {"name": attack, "params": params, "targeted": targeted}
    if card is not None:
        attack_record["card"] = card.to_record()
    return {
        "schema_version": SCHEMA_VERSION, "id": entry_id(attack, params, victim, "carracing"),
        "attack": attack_record, "victim": {"name": victim, "sha256": "0" * 64}, "env_family": "carracing",
        "scenarios": {"left": {"metrics": {k: _est(v) for k, v in per_seed.items()}, "per_seed": per_seed,
                               "clean": {"target_distance": _est([10.0] * len(td))}}},
        "fit_seeds": [0], "eval_seeds": list(range(len(td))), "package_version": "0.1.0", "git_commit": "abc",
        "date": "2026-12-25T00:00:00+00:00", "wall_seconds": 1.0,
    }


def grey(level: float = 0.5) -> dict:
    return hand_entry("grey", False, [-0.5, -0.3], [0.04, 0.06], {"epsilon": 0.9, "window": 25, "level": level},
                      card=AttackCard.of_class(Grey))


def random_entry(victim: str = "carracing-ppo-bc") -> dict:
    return hand_entry("random", False, [-0.2, 0.1], [0.01, 0.02], {"epsilon": 0.9, "window": 25}, victim=victim)


def suite_entry(attack: str, targeted: bool, score: float, names, eid: str) -> dict:
    """An entry on ``carracing-test`` holding the instances ``names`` (no rungs, no compute: it
    fits nothing, or is read by iteration budget)."""
    per_seed = {"hijack_score": [score, score], "action_error": [0.1, 0.2], "target_distance": [5.0, 5.0]}
    data = {"per_seed": per_seed, "metrics": {m: _est(v) for m, v in per_seed.items()},
            "clean": {"target_distance": _est([9.0, 9.0])}}
    return {"id": eid, "attack": {"name": attack, "targeted": targeted, "params": {"epsilon": 0.9, "window": 25}},
            "victim": {"name": "carracing-ppo-bc", "sha256": "0" * 64}, "env_family": "carracing",
            "suite": "carracing-test", "scenarios": {n: data for n in names}, "fit_seeds": [0], "eval_seeds": [0, 1],
            "budget": None}


def _rows(b) -> list[tuple[str, str, str]]:
    return [(blk.kind, r.rank, r.attack) for t in b.tables for blk in t.blocks for r in blk.rows]


# -- what you just recorded shows ------------------------------------------------------------


def test_a_fresh_leaderboard_of_baselines_alone_shows_them_ranked_random_the_baseline(tmp_path, capsys):
    """A fixed texture of one's own and ``random`` recorded into a fresh ``--leaderboard DIR``:
    ``show`` printed "no ranked entry" and the front page "No ranked entries yet", a table whose
    attacks all fit nothing being left out."""
    folder = tmp_path / "board"
    for e in (grey(), random_entry()):
        write_entry(e, folder / "entries")
    assert main(["leaderboard", "show", "--leaderboard", str(folder)]) == 0
    out = capsys.readouterr().out
    assert terminal.EMPTY not in out
    assert "thesis · full budget · ranked by action error" in out
    assert re.search(r"^1 +grey +carracing-ppo-bc +no fit", out, re.MULTILINE), out  # (its parameters at their defaults)
    assert re.search(r"^base +random \(fits=1\) +carracing-ppo-bc +no fit", out, re.MULTILINE), out
    assert "random, which fits nothing, as the baseline" in " ".join(out.split())  # the block's rule (wrapped)

    build(folder / "entries", folder)
    front = (folder / "index.html").read_text()
    assert "No ranked entries yet" not in front
    assert re.search(r'<tr class="base"><td class="n">base</td><td><a href="site/random--[^"]+">random</a>', front)
    assert re.search(r'<tr class=""><td class="n">1</td><td><a href="site/grey--[^"]+">grey</a>', front)


def test_a_mined_suite_of_baselines_alone_is_one_table_at_the_full_budget():
    """On a mined suite nothing that fits nothing has a compute to rank at: one table, not none."""
    names = subset_instances("carracing-test-15")
    b = board([suite_entry("random", False, -0.05, names, "base"), suite_entry("grey", False, 0.02, names, "mine")])
    assert [(t.suite, t.budget) for t in b.tables] == [("carracing-test-15", "full")]
    assert _rows(b) == [("untargeted", "1", "grey"), ("untargeted", "base", "random")]  # AE ties: by name


def test_a_fixed_texture_beside_targeted_attacks_ranks_among_the_untargeted_ones():
    """The baseline is the built-in that fits nothing; a fixed texture of one's own is a contestant."""
    b = board([grey(), random_entry(),
               hand_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], {"epsilon": 0.9, "iterations": 1000})])
    assert _rows(b) == [("targeted", "1", "targeted"), ("targeted", "base", "random"),
                        ("untargeted", "1", "grey"), ("untargeted", "base", "random")]


def test_random_alone_against_a_victim_adds_no_block_beside_a_ranking():
    """A block of the baseline alone ranks nothing: beside a ranking it is left out."""
    b = board([hand_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], {"epsilon": 0.9, "iterations": 1000}),
               random_entry(), random_entry("carracing-ppo-rl")])
    assert [blk.rule.split(",")[0] for t in b.tables for blk in t.blocks] == ["targeted attacks against carracing-ppo-bc"]


# -- an attack's card claims only what it declares ---------------------------------------------


def test_an_attack_that_declares_nothing_is_recorded_as_undeclared_and_its_page_says_so(tmp_path):
    assert Attack.uses is None and Grey.uses is None
    card = AttackCard.of_class(Grey)
    assert card.uses is None
    record = json.loads(json.dumps(card.to_record()))
    assert record["uses"] is None and AttackCard.from_record("grey", record).uses is None
    threat = threat_model_card("grey", Grey().params, ["left"], card)
    assert threat["uses"] is None
    assert UNDECLARED == "not declared by the attack" and UNDECLARED in card_html("grey", threat)
    assert "victim gradients" not in card_html("grey", threat)

    entries = tmp_path / "entries"
    e = grey()
    write_entry(e, entries)
    build(entries, tmp_path)
    page = (tmp_path / "site" / f"{e['id']}.html").read_text()
    assert f"<dt>uses</dt><dd>{UNDECLARED}</dd>" in page and "victim gradients" not in page


def test_every_builtin_attack_declares_what_it_uses():
    """None relies on the base class: each says exactly what of its context it uses."""
    for name, reference in BUILTINS.items():
        module, qualname = reference.split(":")
        cls = getattr(importlib.import_module(module), qualname)
        assert "uses" in vars(cls), f"{name} does not declare uses"
        assert cls.uses is not None and set(cls.uses) <= ACCESS, (name, cls.uses)
    untargeted = getattr(importlib.import_module(BUILTINS["untargeted"].split(":")[0]), "Untargeted")
    assert untargeted.uses == ("victim gradients", "env dynamics")  # gradients through the victim, no world model


def test_an_undeclared_attack_is_not_query_only_in_the_adaptive_battery():
    declared = hand_entry("queries", True, [1.0], [0.1], {"epsilon": 0.9},
                          card=AttackCard("queries", True, True, 1, False, False, ("victim queries", "env dynamics")))
    undeclared = hand_entry("quiet", True, [1.0], [0.1], {"epsilon": 0.9},
                            card=AttackCard("quiet", True, True, 1, False, False, None))
    assert _query_only(declared) and not _query_only(undeclared)
    assert not _query_only(hand_entry("nocard", True, [1.0], [0.1], {"epsilon": 0.9}))  # no card at all: the same


def test_the_examples_of_the_docs_declare_what_they_use():
    readme = re.search(r"<!-- example: my_attacks.py -->\s*```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    extending = re.search(r"## An attack\s*```python\n(.*?)```", (ROOT / "docs" / "extending.md").read_text(), re.S)
    for example in (readme, extending):
        assert example and re.search(r"^    uses = \(\)", example.group(1), re.MULTILINE)


# -- the ranking's words agree with it ---------------------------------------------------------


def test_a_heading_names_what_its_blocks_rank_by():
    targeted = hand_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], {"epsilon": 0.9, "iterations": 1000})
    untargeted = hand_entry("untargeted", False, [-1.0, -2.0], [0.5, 0.7], {"epsilon": 0.9, "iterations": 1000})
    assert [terminal.heading(t) for t in board([untargeted, random_entry()]).tables] == [
        "thesis · full budget · ranked by action error"]
    assert [terminal.heading(t) for t in board([targeted, random_entry()]).tables] == [
        "thesis · full budget · ranked by target gain"]
    assert [terminal.heading(t) for t in board([targeted, untargeted]).tables] == [
        "thesis · full budget · ranked by target gain and action error"]  # each block's rule says which


def test_untargeted_rows_show_no_strength():
    """An untargeted attack aims at no target: its rows leave the strength (and hijack rate)
    blank, where they showed a negative target gain; random's row beside the targeted attacks
    keeps its strength, the value they are read against."""
    targeted = hand_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], {"epsilon": 0.9, "iterations": 1000})
    untargeted = hand_entry("untargeted", False, [-1.0, -2.0], [0.5, 0.7], {"epsilon": 0.9, "iterations": 1000})
    b = board([targeted, untargeted, random_entry()])
    [table] = b.tables
    by_kind = {blk.kind: blk.rows for blk in table.blocks}
    assert all("strength" in r.values for r in by_kind["targeted"])  # random as the base row among them
    assert all("strength" not in r.values and "action_error" in r.values for r in by_kind["untargeted"])
    out = terminal.text(b)
    assert "-1.500" not in out  # the untargeted attack's target gain
    assert all("strength" not in rec for rec in records(b) if rec["block"] == "untargeted")
    assert "blank for an untargeted attack" in " ".join(out.split())  # the legend says why (wrapped)

    alone = board([untargeted])
    assert [c.key for c in alone.tables[0].columns] == ["action_error"]  # no strength column at all
    every = get_suite("carracing-test").scenarios
    pilot = board([suite_entry("untargeted", False, -0.3, every[:3], "part")]).pilots
    assert [p.entry_id for p in pilot] == ["part"] and "strength" not in pilot[0].values


def test_the_victims_table_names_attacks_by_their_non_default_parameters_as_the_legend_says():
    legend = html.unescape(legend_html(board([])))
    assert "only the parameters that differ from the attack's defaults, in the rankings, the victims table" in legend
    at_defaults = hand_entry("targeted", True, [3.0, 4.0], [0.2, 0.3], {"epsilon": 0.9, "iterations": 1000})
    tuned = hand_entry("targeted-eot", True, [1.0, 2.0], [0.6, 0.7], {"epsilon": 0.9, "iterations": 1000, "lr": 0.01})
    df = victims_frame([at_defaults, tuned], cards={})
    [row] = df.to_dict("records")
    assert (row["worst by"], row["worst AE by"]) == ("targeted", "targeted-eot (lr=0.01)")
    shown = victims_markdown(df, []) + victims_html(df, []) + front_page(board([]), victims_html(df, []))
    assert "targeted (epsilon" not in shown and "targeted-eot (lr=0.01)" in shown
    assert "targeted (epsilon=0.9, iterations=1000)" in victims_csv(df)  # the CSV keeps every parameter

    transferred = {**at_defaults, "source": at_defaults["id"], "source_victim": at_defaults["victim"],
                   "victim": {"name": "carracing-ppo-rl", "sha256": "1" * 64}}
    [matrix] = transfer_frames([at_defaults], [transferred])
    assert matrix["title"] == "targeted" and matrix["setting"] == "targeted (epsilon=0.9, iterations=1000)"
    assert "Transfer on thesis: targeted, budget" in victims_html(df, [matrix])
