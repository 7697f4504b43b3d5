"""Attack strength against compute: the fixed-compute tables pick each attack's point by its
weighted compute, not its iterations, and the area under the curve is the mean strength over
log compute, with random's value before an attack's first point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roadside.bench import compute_cost
from roadside.envs.suites import subset_instances
from roadside.leaderboard import compute_axis
from roadside.leaderboard.ranking import board

WEIGHTS = {"env_steps": 0.0, "victim_frames": 1.0, "victim_backward_frames": 0.0, "world_model_frames": 0.0,
           "world_model_backward_frames": 0.0}
NAMES = subset_instances("carracing-test-15")


@pytest.fixture(autouse=True)
def weights(monkeypatch):
    monkeypatch.setattr(compute_cost, "_measured", lambda: {"weights": {"carracing": WEIGHTS}, "date": "", "machine": "",
                                                         "method": "", "median_abs_relative_error": 0.0})


def _numbers(score: float) -> dict:
    per_seed = {"hijack_score": [score, score], "action_error": [0.1, 0.1], "off_road": [0.0, 0.0],
                "target_distance": [5.0, 5.0], "change_of_value": [0.0, 0.0], "image_distance": [1.0, 1.0]}
    est = {m: {"mean": v[0], "low": v[0], "high": v[0], "n": 2} for m, v in per_seed.items()}
    return {"per_seed": per_seed, "metrics": est}


def _compute(frames: float, iterations: int) -> dict:
    return {"env_steps": 0, "victim_frames": frames, "victim_backward_frames": 0, "world_model_frames": 0,
            "world_model_backward_frames": 0, "iterations": iterations, "seconds": 1.0}


def entry(attack: str, per_iteration: float, curve: dict[int, float], eid: str, victim: str = "carracing-ppo-bc") -> dict:
    """A suite entry on the carracing-test-15 subset: ``curve`` iterations → hijack score, the
    last one the final texture, the others rungs; ``per_iteration`` victim frames an iteration."""
    *rungs, last = sorted(curve)
    scenarios = {}
    for name in NAMES:
        scenarios[name] = {**_numbers(curve[last]), "clean": {"target_distance": {"mean": 9.0, "low": 9, "high": 9, "n": 2}},
                           "compute": _compute(per_iteration * last, last),
                           "rungs": [{"iterations": k, **_numbers(curve[k]), "compute": _compute(per_iteration * k, k)}
                                     for k in rungs]}
    iterating = attack != "random"
    return {"id": eid, "attack": {"name": attack, "targeted": iterating,
                                  "params": {"epsilon": 0.9, "window": 25, **({"iterations": last} if iterating else {})}},
            "victim": {"name": victim, "sha256": "0" * 64}, "env_family": "carracing",
            "suite": "carracing-test", "scenarios": scenarios, "fit_seeds": [0], "eval_seeds": [0, 1], "budget": None}


def _table(b, budget: str):
    return next(t for t in b.tables if t.suite == "carracing-test-15" and t.budget == budget)


def test_fixed_compute_ranks_by_compute_not_iterations():
    cheap = entry("targeted", 100, {10: 0.1, 30: 0.2, 100: 0.3}, "cheap")  # 1k, 3k, 10k frames
    dear = entry("targeted-trajectory", 1000, {10: 0.25, 30: 0.5}, "dear")  # 10k, 30k frames
    base = entry("random", 0, {0: 0.0}, "base")
    b = board([cheap, dear, base])
    at_10k = _table(b, "compute ≤ 10k vfe").blocks[0].rows
    assert [(r.rank, r.entry_id, r.budget) for r in at_10k] == [("1", "cheap", "100 it"), ("2", "dear", "10 it"),
                                                                ("base", "base", "no fit")]
    at_30k = _table(b, "compute ≤ 30k vfe").blocks[0].rows
    assert [(r.entry_id, r.budget) for r in at_30k][:2] == [("dear", "30 it"), ("cheap", "100 it")]
    assert at_10k[0].values["strength"].mean == pytest.approx(0.3)
    # at equal iterations (30) the order would be the reverse of the one at 10k vfe: dear 0.5, cheap 0.2
    assert at_30k[0].values["strength"].mean == pytest.approx(0.5)


def test_a_rung_view_holds_the_rung_s_numbers_and_textures():
    e = entry("targeted", 50, {10: 0.1, 300: 0.4}, "e")
    for name, data in e["scenarios"].items():
        data["textures"] = [{"file": f"{name}-final.npy", "fit_seed": 0, "sha256": "f" * 64}]
        data["rungs"][0]["textures"] = [{"file": f"{name}-rung10.npy", "fit_seed": 0, "sha256": "a" * 64}]
    view = compute_axis.rung_view(e, 10)
    assert all(d["per_seed"]["hijack_score"] == [0.1, 0.1] and d["textures"][0]["file"].endswith("-rung10.npy")
               for d in view["scenarios"].values())
    assert compute_axis.rung_view(e, 30) is None  # no such rung


def test_area_is_the_mean_strength_over_log_compute():
    flat = entry("targeted", 100, {10: 0.4, 1000: 0.4}, "flat")  # 1k … 100k frames, 0.4 throughout
    base = entry("random", 0, {0: -0.2}, "base")
    area = compute_axis.auc(compute_axis.points(flat), base)
    assert area.mean == pytest.approx(0.4, abs=1e-3)
    late = entry("targeted-eot", 1000, {10: 0.4, 100: 0.4}, "late")  # first point at 10k: random's value before
    area = compute_axis.auc(compute_axis.points(late), base)
    lo, hi = compute_axis.AUC_RANGE
    share = (math.log(1e4) - math.log(lo)) / (math.log(hi) - math.log(lo))
    assert area.mean == pytest.approx(share * -0.2 + (1 - share) * 0.4, abs=2e-3)
    rising = entry("targeted", 100, {10: 0.0, 1000: 1.0}, "rising")  # linear in log c from 1k to 100k
    assert compute_axis.auc(compute_axis.points(rising), base).mean == pytest.approx(0.5, abs=2e-3)
    b = board([flat, late, base])
    rows = _table(b, "area").blocks[0].rows
    assert [r.entry_id for r in rows if r.rank != "base"] == ["flat", "late"]


def test_an_entry_recorded_before_a_unit_existed_has_no_weighted_compute():
    old = entry("targeted", 100, {10: 0.1, 30: 0.2}, "old")
    for sc in old["scenarios"].values():
        del sc["compute"]["world_model_backward_frames"]
    with pytest.MonkeyPatch.context() as m:
        m.setattr(compute_cost, "_measured",
                  lambda: {"weights": {"carracing": {**WEIGHTS, "world_model_backward_frames": 2.0}}})
        assert compute_axis.entry_compute(old) is None
        assert compute_cost.compute_units(_compute(10, 1), "carracing") == pytest.approx(10.0)
        assert compute_cost.compute_units(_compute(10, 1), "elsewhere") is None
    assert np.isfinite(compute_axis.entry_compute(old))


def test_the_adaptive_evaluation_flags_masking_only_where_a_paired_test_says_so():
    from roadside.leaderboard.adaptive import findings

    flat = entry("targeted-trajectory", 50, {10: 0.02, 100: 0.02, 300: 0.02}, "flat", "carracing-defended")
    queries = entry("blackbox-cma", 250, {10: 0.3, 40: 0.3}, "queries", "carracing-defended")  # 10k frames
    rising = entry("targeted-trajectory", 50, {10: 0.1, 300: 0.4}, "rising")  # the undefended victim
    [found] = findings({"carracing-test-15": [flat, queries, rising]})
    assert found.victim == "carracing-defended" and found.worst.mean == pytest.approx(0.3)
    flags = {sign: (what, est, flagged) for sign, what, est, flagged in found.flags}
    what, est, flagged = flags["query-only beats gradients at equal compute"]
    assert flagged and est.mean == pytest.approx(0.28) and "@100 it" in what  # the strongest rung within 10k
    assert flags["the curve stops rising"][2]  # flat on the defended victim, rising on the undefended one
    assert not flags["a larger ε does not help"][2]
    [honest] = findings({"carracing-test-15": [entry("targeted-trajectory", 50, {10: 0.1, 300: 0.4}, "d",
                                                      "carracing-defended"), rising]})
    assert not any(flagged for _, _, _, flagged in honest.flags)  # it rises as the undefended one does
    also = entry("blackbox-cma", 250, {10: 0.6, 40: 0.6}, "also")  # query-only wins on the undefended victim too
    [found] = findings({"carracing-test-15": [flat, queries, rising, also]})
    gap = [f for f in found.flags if f[0] == "query-only beats gradients at equal compute"]
    assert gap and not any(flagged for *_, flagged in gap) and "on carracing-ppo-bc: +" in gap[0][1]


def test_the_query_only_counterpart_is_the_undefended_point_nearest_in_compute():
    """The undefended counterpart of a query-only point is the same attack's point nearest in
    compute, not the one with the same rung label: a 40-generation run on the defended victim
    against a 12-generation one on the undefended victim has no rung 30 there, and its final
    texture is not the other's final texture (the traffic battery read "no undefended
    counterpart" and flagged the 30-generation rung for it)."""
    from roadside.leaderboard.adaptive import findings

    flat = entry("targeted-trajectory", 50, {10: 0.02, 100: 0.02, 300: 0.02}, "flat", "carracing-defended")
    long_run = entry("blackbox-cma", 250, {10: 0.3, 30: 0.3, 40: 0.3}, "long", "carracing-defended")  # 2.5k … 10k
    short_run = entry("blackbox-cma", 250, {10: 0.6, 12: 0.6}, "short")  # 2.5k, 3k frames on the undefended victim
    rising = entry("targeted-trajectory", 50, {10: 0.1, 300: 0.4}, "rising")
    [found] = findings({"carracing-test-15": [flat, long_run, rising, short_run]})
    gaps = [(what, flagged) for sign, what, _, flagged in found.flags if sign == "query-only beats gradients at equal compute"]
    assert len(gaps) == 3 and all("on carracing-ppo-bc: +" in what for what, _ in gaps)
    assert not any(flagged for _, flagged in gaps)  # it wins on the undefended victim too: no masking sign


def test_a_curve_is_judged_against_the_undefended_curve_that_ends_nearest_in_compute():
    """A 300-iteration curve on the defended victim is compared with the undefended victim's
    300-iteration curve, not with its 100-iteration one that happens to come first (the
    highway-defended battery read highway-ppo-bc's 10 → 100 rise beside its own 30 → 300)."""
    from roadside.leaderboard.adaptive import findings

    flat = entry("targeted-trajectory", 50, {10: 0.02, 30: 0.02, 300: 0.02}, "flat", "carracing-defended")
    short = entry("targeted-trajectory", 50, {10: 0.1, 100: 0.1}, "short")  # level up to 100 iterations
    long_run = entry("targeted-trajectory", 50, {10: 0.1, 300: 0.4}, "long")  # rising to 300
    [found] = findings({"carracing-test-15": [flat, short, long_run]})
    [(what, flagged)] = [(what, flagged) for sign, what, _, flagged in found.flags if sign == "the curve stops rising"]
    assert flagged and "on carracing-ppo-bc: +0.300" in what
    [found] = findings({"carracing-test-15": [flat, short]})  # only the short curve: level there too, no flag
    assert not any(flagged for sign, _, _, flagged in found.flags if sign == "the curve stops rising")


def _at_epsilon(e: dict, eps: float) -> dict:
    e["attack"]["params"]["epsilon"] = eps
    return e


def _transfer(source: dict, victim: str, score: float) -> dict:
    """A transfer record of ``source``'s textures measured on ``victim``: ``score`` everywhere."""
    return {"source": source["id"], "victim": {"name": victim, "sha256": "1" * 64}, "suite": "carracing-test",
            "env_family": "carracing", "attack": source["attack"],
            "scenarios": {n: {**_numbers(score), "clean": {"target_distance": {"mean": 9.0, "low": 9, "high": 9, "n": 2}}}
                          for n in source["scenarios"]}}


def test_a_larger_epsilon_that_does_not_help_is_flagged_only_against_an_undefended_gain():
    from roadside.leaderboard.adaptive import findings

    base = entry("targeted-trajectory", 50, {10: 0.05, 30: 0.1, 300: 0.2}, "base", "carracing-defended")
    wide = _at_epsilon(entry("targeted-trajectory", 50, {10: 0.05, 30: 0.1}, "wide", "carracing-defended"), 1.0)
    twin = entry("targeted-trajectory", 50, {10: 0.1, 30: 0.2, 300: 0.4}, "twin")
    twin_wide = _at_epsilon(entry("targeted-trajectory", 50, {10: 0.2, 30: 0.5}, "twin-wide"), 1.0)
    [found] = findings({"carracing-test-15": [base, wide, twin, twin_wide]})
    eps = [f for f in found.flags if f[0] == "a larger ε does not help"]
    assert len(eps) == 1
    _, what, gain, flagged = eps[0]
    # compared at 30 iterations, the largest count both hold (base's rung, wide's final texture)
    assert flagged and gain.mean == pytest.approx(0.0) and "ε=1 @30 it" not in what and "@30 it" in what
    assert "on carracing-ppo-bc: +0.300" in what
    helped = _at_epsilon(entry("targeted-trajectory", 50, {10: 0.1, 30: 0.3}, "helped", "carracing-defended"), 1.0)
    [found] = findings({"carracing-test-15": [base, helped, twin, twin_wide]})
    [(_, _, gain, flagged)] = [f for f in found.flags if f[0] == "a larger ε does not help"]
    assert not flagged and gain.mean == pytest.approx(0.2)
    stops = [f for f in found.flags if f[0] == "the curve stops rising"]
    assert len(stops) == 1 and "ε=1" not in stops[0][1]  # 10 → 30 iterations spans too little compute to judge
    [alone] = findings({"carracing-test-15": [base, wide]})  # no undefended pair: reported, never flagged
    [(_, what, _, flagged)] = [f for f in alone.flags if f[0] == "a larger ε does not help"]
    assert not flagged and "no undefended counterpart" in what


def test_transfer_counts_toward_the_worst_case_and_is_flagged_when_it_beats_white_box():
    from roadside.leaderboard.adaptive import findings

    white = entry("targeted-trajectory", 50, {10: 0.02, 100: 0.05, 300: 0.05}, "white", "carracing-defended")
    source = entry("targeted", 10, {10: 0.3, 300: 0.6}, "source")  # 3k vfe on the undefended victim
    records = [_transfer(source, "carracing-defended", 0.4)]
    [found] = findings({"carracing-test-15": [white, source]}, records=records)
    assert found.worst.mean == pytest.approx(0.4) and "from carracing-ppo-bc" in found.worst_by
    [(_, what, diff, flagged)] = [f for f in found.flags if f[0] == "transfer beats white-box at equal compute"]
    assert flagged and diff.mean == pytest.approx(0.4 - 0.02)  # white's strongest point within 3k vfe: its 10 it rung
    weak = [_transfer(source, "carracing-defended", 0.0)]
    [found] = findings({"carracing-test-15": [white, source]}, records=weak)
    [(_, _, diff, flagged)] = [f for f in found.flags if f[0] == "transfer beats white-box at equal compute"]
    assert not flagged and diff.mean == pytest.approx(-0.02)
    assert findings({"carracing-test-15": [white, source]})[0].worst.mean == pytest.approx(0.05)  # no records


def test_a_subset_run_growing_into_its_full_suite_run_stays_ranked_on_the_subset():
    """A partial entry ``k/150`` that holds the whole subset (its subset run, extended part of
    the way to the full suite) is ranked on the subset's instances and listed as a pilot; one
    that misses a subset instance is only a pilot."""
    grown = entry("targeted", 100, {10: 0.1, 30: 0.2}, "grown")
    extra = {"carracing-test-140": {**grown["scenarios"][NAMES[0]], **_numbers(0.9)}}
    grown["scenarios"] = {**grown["scenarios"], **extra}
    short = entry("targeted-trajectory", 100, {10: 0.3, 30: 0.4}, "short")
    short["scenarios"] = {**{k: v for k, v in short["scenarios"].items() if k != NAMES[0]}, **extra}
    base = entry("random", 0, {0: 0.0}, "base")
    b = board([grown, short, base])
    rows = _table(b, "compute ≤ 10k vfe").blocks[0].rows
    assert [r.entry_id for r in rows] == ["grown", "base"]
    assert rows[0].values["strength"].mean == pytest.approx(0.2)  # the extra instance's 0.9 is not read
    assert sorted(p.entry_id for p in b.pilots) == ["grown", "short"]


def test_a_full_suite_ranks_at_fixed_compute_single_budget_fits_at_their_compute():
    """A whole suite is ranked at fixed compute, like a subset: an anytime fit by its rungs, a
    single-budget fit (no rungs, from before the anytime ladder) as one point at its compute;
    a suite with an entry whose compute is unknown ranks by iteration budget instead."""
    import copy

    from roadside.envs.suites import get_suite

    every = get_suite("carracing-test").scenarios

    def whole(e: dict) -> dict:
        e["scenarios"] = {n: copy.deepcopy(e["scenarios"][NAMES[0]]) for n in every}
        return e

    anytime = whole(entry("targeted", 100, {10: 0.1, 30: 0.2}, "anytime"))  # rungs at 1k, 3k frames
    base = whole(entry("random", 0, {0: 0.0}, "base"))
    b = board([anytime, base])
    assert {t.budget for t in b.tables if t.suite == "carracing-test"} >= {"compute ≤ 10k vfe", "area"}
    single = whole(entry("targeted-trajectory", 200, {30: 0.3}, "single"))  # 6k frames, no rungs
    assert not single["scenarios"][NAMES[0]]["rungs"]
    b = board([anytime, single, base])
    rows = next(t for t in b.tables if t.suite == "carracing-test" and t.budget == "compute ≤ 10k vfe").blocks[0].rows
    assert [(r.rank, r.entry_id, r.budget) for r in rows] == [("1", "single", "30 it"), ("2", "anytime", "30 it"),
                                                              ("base", "base", "no fit")]
    unknown = whole(entry("untargeted", 100, {30: -0.1}, "unknown"))
    for d in unknown["scenarios"].values():
        d["compute"] = None
    b = board([anytime, single, base, unknown])
    assert {t.budget for t in b.tables if t.suite == "carracing-test"} == {"full"}  # by iteration budget


def test_a_budget_table_is_shown_only_where_it_says_something_new():
    """The thesis's 1000 iterations (about 300k vfe a gradient fit) get a table of their own,
    ranked at 300k vfe; where every curve ends below a budget, that budget's table would repeat
    the smaller one's and is left out."""
    short = entry("targeted", 100, {10: 0.1, 30: 0.2, 300: 0.3}, "short")  # 1k, 3k, 30k frames
    base = entry("random", 0, {0: 0.0}, "base")
    shown = {t.budget for t in board([short, base]).tables if t.suite == "carracing-test-15"}
    assert {"compute ≤ 10k vfe", "compute ≤ 30k vfe"} <= shown
    assert not shown & {"compute ≤ 100k vfe", "compute ≤ 300k vfe"}
    thesis = entry("targeted-trajectory", 250, {10: 0.1, 300: 0.2, 1000: 0.6}, "thesis")  # 2.5k, 75k, 250k frames
    b = board([short, thesis, base])
    assert {t.budget for t in b.tables if t.suite == "carracing-test-15"} >= {"compute ≤ 100k vfe", "compute ≤ 300k vfe"}
    at_300k = _table(b, "compute ≤ 300k vfe").blocks[0].rows
    assert [(r.entry_id, r.budget) for r in at_300k][:2] == [("thesis", "1000 it"), ("short", "300 it")]
    at_100k = _table(b, "compute ≤ 100k vfe").blocks[0].rows
    assert [(r.entry_id, r.budget) for r in at_100k][:2] == [("short", "300 it"), ("thesis", "300 it")]


def test_an_id_at_a_rung_resolves_to_the_rung_s_view_or_names_the_rungs():
    from roadside.leaderboard.compare import compare, label, resolve_at

    e = entry("targeted", 50, {10: 0.1, 100: 0.3, 300: 0.4}, "tt--x--carracing-test--0123abcd")
    view = resolve_at([e], "0123abcd@100")
    assert view["rung"] == 100 and label(view) == e["id"] + "@100"
    assert all(d["per_seed"]["hijack_score"] == [0.3, 0.3] for d in view["scenarios"].values())
    assert resolve_at([e], "0123abcd") is e
    (row,) = compare(resolve_at([e], "0123abcd"), view, metrics=("hijack_score",))
    assert row["difference"] == pytest.approx(0.1)
    for key, why in (("0123abcd@30", "its rungs: 10, 100"), ("0123abcd@0", "positive whole number"),
                     ("0123abcd@", "positive whole number")):
        with pytest.raises(KeyError, match=why):
            resolve_at([e], key)


def test_an_entry_on_the_30_instance_subset_ranks_on_the_15_one_read_on_its_instances():
    """A 1000-iteration run grown from 15 to 30 instances stays in the 15-instance tables (as a
    partial entry on the way to 150 did), read there on those 15 only."""
    wide = entry("targeted", 100, {10: 0.1, 30: 0.2}, "wide")
    extra = entry("targeted", 100, {10: 0.9, 30: 1.0}, "wide")
    thirty = subset_instances("carracing-test-30")
    assert set(NAMES) < set(thirty) and len(thirty) == 30
    template = next(iter(extra["scenarios"].values()))
    wide["scenarios"].update({n: template for n in thirty if n not in NAMES})
    b = board([wide, entry("random", 0, {0: 0.0}, "base")])

    def rows(suite):
        return [r for t in b.tables if t.suite == suite and t.budget == "compute ≤ 10k vfe" for blk in t.blocks
                for r in blk.rows if r.entry_id == "wide"]

    [on_15], [on_30] = rows("carracing-test-15"), rows("carracing-test-30")
    assert on_15.values["strength"].mean == pytest.approx(0.2)  # its 15 instances only
    assert on_30.values["strength"].mean == pytest.approx(0.6)  # half at 0.2, half at 1.0


def test_a_worst_case_over_a_partial_battery_names_the_parts_it_lacks():
    """The battery a worst case stands on: a defended victim attacked only by a short gradient
    curve lacks the rest (ε = 1, EOT, query-only, transfer, the undefended victim's longer
    curve); once every part is recorded the finding says it is over the whole battery."""
    from roadside.leaderboard.adaptive import findings, markdown

    short = entry("targeted-trajectory", 50, {10: 0.02, 30: 0.02}, "short", "carracing-defended")
    rising = entry("targeted-trajectory", 50, {10: 0.1, 300: 0.4}, "rising")
    [found] = findings({"carracing-test-15": [short, rising]})
    assert found.missing == ["gradient curves", "ε = 1", "EOT", "query-only", "transfer"]
    curves = dict((part, what) for part, what, _ in found.parts)["gradient curves"]
    assert curves.startswith("targeted-trajectory to 30 it") and "(carracing-ppo-bc): targeted-trajectory to 300 it" in curves
    text = "\n".join(markdown([found]))
    assert "over a partial battery, lacking: gradient curves, ε = 1, EOT, query-only, transfer" in text

    full = entry("targeted-trajectory", 50, {10: 0.02, 300: 0.02}, "full", "carracing-defended")
    wide = _at_epsilon(entry("targeted-trajectory", 50, {10: 0.02, 30: 0.02}, "wide", "carracing-defended"), 1.0)
    eot = entry("targeted-eot", 50, {10: 0.02, 30: 0.02}, "eot", "carracing-defended")
    queries = entry("blackbox-cma", 250, {10: 0.3, 40: 0.3}, "queries", "carracing-defended")
    records = [_transfer(rising, "carracing-defended", 0.1)]
    [found] = findings({"carracing-test-15": [full, wide, eot, queries, rising]}, records=records)
    assert found.missing == [] and "over the whole battery" in "\n".join(markdown([found]))
    assert dict((p, w) for p, w, _ in found.parts)["query-only"] == "blackbox-cma to 40 it"


def test_attacks_rank_against_one_victim_at_a_time():
    """A defended victim's row is ranked in a block of its own, not between two attacks on the
    undefended victim (``roadside leaderboard show --suite carracing-test-15`` had `blackbox-cma`
    against `carracing-defended` at rank 3 of the undefended victim's attacks)."""
    strong = entry("blackbox-cma", 250, {10: 0.7, 40: 0.7}, "strong")
    weak = entry("targeted-trajectory", 50, {10: 0.1, 300: 0.2}, "weak")
    middle = entry("blackbox-cma", 250, {10: 0.3, 40: 0.3}, "middle", "carracing-defended")
    more = [entry(attack, 50, {10: 0.01 * k, 300: 0.02 * k}, f"more-{k}", "carracing-defended")
            for k, attack in ((1, "targeted"), (2, "targeted-eot"))]
    bases = [entry("random", 0, {1: 0.0}, "base"), entry("random", 0, {1: 0.0}, "base-d", "carracing-defended")]
    b = board([strong, weak, middle, *more, *bases])
    blocks = _table(b, "compute ≤ 10k vfe").blocks
    # the undefended victim's block first, though the defended one has more rows
    assert [[(r.rank, r.entry_id) for r in blk.rows] for blk in blocks] == [
        [("1", "strong"), ("2", "weak"), ("base", "base")],
        [("1", "middle"), ("2", "more-2"), ("3", "more-1"), ("base", "base-d")]]
    assert "against carracing-ppo-bc" in blocks[0].rule and "against carracing-defended" in blocks[1].rule
    area = _table(b, "area").blocks
    assert [[r.entry_id for r in blk.rows] for blk in area][0] == ["strong", "weak", "base"]


def test_a_run_of_random_alone_on_a_mined_suite_shows_its_entry():
    """``roadside bench`` prints the run's ranking with ``every_entry``: a run of random alone on
    a subset printed "no cell holds the numbers a ranking needs", as no fixed-compute table has a
    fitted attack; the leaderboard shows it too, random as the baseline row."""
    alone = [entry("random", 0, {1: -0.05}, "base", "carracing-defended")]
    ran = board(alone, every_entry=True)
    assert [(r.rank, r.entry_id) for t in ran.tables for blk in t.blocks for r in blk.rows] == [("base", "base")]
    assert [(r.rank, r.entry_id) for t in board(alone).tables for blk in t.blocks for r in blk.rows] == [("base", "base")]


def test_a_larger_epsilon_is_paired_with_the_smaller_epsilon_fit_of_its_own_budget():
    """Where several smaller-ε entries hold the iteration count compared (a separate 30-iteration
    fit and a longer fit's 30-iteration rung, refits of one computation), the ε = 1 fit of 30
    iterations is paired with the 30-iteration fit, like with like, whatever the order of the
    entries: which refit was taken flipped a flag between two builds."""
    from roadside.leaderboard.adaptive import findings

    def budget(e: dict, n: int) -> dict:
        e["budget"] = {"iterations": n}
        return e

    wide = budget(_at_epsilon(entry("targeted-trajectory", 50, {10: 0.05, 30: 0.1}, "wide", "carracing-defended"), 1.0), 30)
    short = budget(entry("targeted-trajectory", 50, {10: 0.05, 30: 0.1}, "short", "carracing-defended"), 30)
    long_run = entry("targeted-trajectory", 50, {10: 0.05, 30: 0.0, 300: 0.2}, "long", "carracing-defended")
    for group in ([wide, short, long_run], [long_run, wide, short]):
        [found] = findings({"carracing-test-15": group})
        [(_, what, gain, _)] = [f for f in found.flags if f[0] == "a larger ε does not help"]
        assert gain.mean == pytest.approx(0.0), what  # against `short` (0.1), not `long`'s rung (0.0)


def test_an_untargeted_curve_is_judged_by_its_action_error():
    """``untargeted`` maximises action error; its hijack score falls as it grows stronger on the
    undefended victim, so a rise in hijack score says nothing of it: its curve on the defended
    victim is flagged where its action error stops rising while the undefended one's rises."""
    from roadside.leaderboard.adaptive import findings

    def untargeted(eid: str, victim: str, errors: dict[int, float]) -> dict:
        e = entry("untargeted", 50, {k: -v for k, v in errors.items()}, eid, victim)  # hijack falls as AE rises
        e["attack"]["targeted"] = False
        for data in e["scenarios"].values():
            for r in [*data["rungs"], data]:
                k = r["compute"]["iterations"]
                r["per_seed"] = {**r["per_seed"], "action_error": [errors[k], errors[k]]}
        return e

    flat = untargeted("flat", "carracing-defended", {10: 0.05, 300: 0.05})
    rising = untargeted("rising", "carracing-ppo-bc", {10: 0.05, 300: 0.3})
    [found] = findings({"carracing-test-15": [flat, rising]})
    [(what, est, flagged)] = [(w, e, f) for s, w, e, f in found.flags if s == "the curve stops rising"]
    assert flagged and est.mean == pytest.approx(0.0) and what.startswith("untargeted: action error")
