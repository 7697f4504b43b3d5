"""The suite tables rank per suite and budget: a 200-iteration run is never ranked against a
30-iteration one, and ``random`` (which does not iterate) stands in every budget's table."""

from __future__ import annotations

from roadside.leaderboard.suite_table import suite_frame, suite_markdown

METRICS = ("hijack_score", "action_error", "change_of_value", "off_road", "target_distance")


def _entry(name: str, attack: str, score: float, iterations: int | None, *, targeted: bool = True) -> dict:
    params = {"epsilon": 0.9} if attack == "random" else {"epsilon": 0.9, "iterations": 1000}
    instances = {f"toy-test-00{k}": {"per_seed": {m: [score + 0.01 * k] * 2 for m in METRICS}} for k in range(3)}
    return {"id": name, "suite": "toy-test", "attack": {"name": attack, "targeted": targeted, "params": params},
            "victim": {"name": "v"}, "fit_seeds": [0], "eval_seeds": [0, 1], "scenarios": instances,
            "budget": {"iterations": iterations} if iterations else None}


def test_each_budget_has_its_own_ranking_and_random_is_in_every_one():
    entries = [_entry("weak-at-200", "targeted", 0.1, 200), _entry("strong-at-30", "targeted-trajectory", 0.6, 30),
               _entry("mid-at-30", "targeted", 0.3, 30), _entry("rand", "random", 0.0, None, targeted=False)]
    df = suite_frame(entries)
    ranked = {b: list(zip(part["rank"], part["id"])) for b, part in df.groupby("budget")}
    # the 200-iteration run ranks first at 200, though the 30-iteration runs score higher
    assert ranked == {"iterations=200": [("1", "weak-at-200"), ("2", "rand")],
                      "iterations=30": [("1", "strong-at-30"), ("2", "mid-at-30"), ("3", "rand")]}
    assert "budget" not in " ".join(df["params"])  # the budget is the table's, not a parameter
    md = suite_markdown(df)
    assert md.index("### toy-test, budget iterations=200") < md.index("### toy-test, budget iterations=30")
    assert md.count("| random |") == 2


def test_a_run_at_the_full_budget_is_ranked_with_random_only():
    df = suite_frame([_entry("rand", "random", 0.0, None, targeted=False), _entry("full", "targeted", 0.2, None),
                      _entry("at-30", "targeted", 0.5, 30)])
    assert list(zip(df["budget"], df["rank"], df["id"])) == [
        ("full", "1", "full"), ("full", "2", "rand"), ("iterations=30", "1", "at-30"), ("iterations=30", "2", "rand")]


def test_an_anytime_fit_stopped_at_a_rung_reads_its_stop_not_its_ladder_top():
    """An entry run with ``--iterations 30`` is a ladder to 1000 stopped at 30: its params say
    ``iterations=30 of 1000`` (a bare ``iterations=1000`` in the 30-iteration table read as a
    contradiction); a fit run to its ladder's top prints its iterations plainly."""
    df = suite_frame([_entry("at-30", "targeted", 0.5, 30), _entry("full", "targeted", 0.2, None)])
    params = dict(zip(df["id"], df["params"]))
    assert params == {"at-30": "epsilon=0.9, iterations=30 of 1000", "full": "epsilon=0.9, iterations=1000"}
