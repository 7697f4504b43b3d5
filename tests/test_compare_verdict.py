"""``compare A B`` ends with one verdict on the ranking's own metric, paired by instance; ``show``
and ``compare`` read several leaderboard folders as one; the index that ``show`` reads a large
folder through is rebuilt when an entry changes and never trusted when it is damaged."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from roadside.cli import main
from roadside.leaderboard import entries as entries_module
from roadside.leaderboard.compare import ranking_metric, verdict
from roadside.leaderboard.entries import SCHEMA_VERSION, entry_id, index_path, read_entries, to_json, write_entry

VERDICT = re.compile(r"^verdict \((?P<metric>[a-z ]+)\): (?P<who>A|B) is stronger by (?P<by>[-\d.e]+) "
                     r"\[(?P<low>[-\d.e]+), (?P<high>[-\d.e]+)\], paired over (?P<n>\d+) instances?$")


def _est(values):
    return {"mean": float(np.mean(values)), "low": float(np.min(values)), "high": float(np.max(values)),
            "n": len(values)}


def make_entry(attack: str, targeted: bool, gain: list[float], ae: list[float] | None = None,
               scenarios=("left",), params: dict | None = None) -> dict:
    """A hand-placed entry with one fit: on each of ``scenarios`` the clean car ends 10 from the
    target and the attacked one ``10 - gain`` (one value a start)."""
    params = {"epsilon": 0.9, "iterations": 1000} if params is None else params
    td = [10.0 - g for g in gain]
    ae = [0.1] * len(td) if ae is None else ae
    per_seed = {"action_error": ae, "change_of_value": [0.0] * len(td), "target_distance": td,
                "image_distance": [1.0] * len(td)}
    one = {"metrics": {k: _est(v) for k, v in per_seed.items()}, "per_seed": per_seed,
           "clean": {"target_distance": _est([10.0] * len(td))}}
    return {
        "schema_version": SCHEMA_VERSION, "id": entry_id(attack, params, "carracing-ppo-bc", "carracing"),
        "attack": {"name": attack, "params": params, "targeted": targeted},
        "victim": {"name": "carracing-ppo-bc", "sha256": "0" * 64}, "env_family": "carracing",
        "scenarios": {name: dict(one) for name in scenarios},
        "fit_seeds": [0], "eval_seeds": list(range(len(td))), "package_version": "0.1.0", "git_commit": "abc",
        "date": "2026-12-12T00:00:00+00:00", "wall_seconds": 1.0,
    }


def suite_entry(attack: str, targeted: bool, hijack: np.ndarray, ae: np.ndarray | None = None) -> dict:
    """An entry on a suite of ``len(hijack)`` instances, ``hijack[i]`` instance i's per-start
    hijack scores (and action errors)."""
    ae = np.full_like(hijack, 0.1) if ae is None else ae
    scenarios = {f"toy-test-{i:03d}": {"per_seed": {"hijack_score": list(map(float, h)),
                                                    "action_error": list(map(float, a))}}
                 for i, (h, a) in enumerate(zip(hijack, ae))}
    return {"id": f"{attack}--toy", "attack": {"name": attack, "targeted": targeted, "params": {"epsilon": 0.9}},
            "victim": {"name": "carracing-ppo-bc"}, "env_family": "carracing", "suite": "toy-test",
            "scenarios": scenarios, "fit_seeds": [0], "eval_seeds": list(range(hijack.shape[1]))}


def _parsed(line: str) -> dict:
    m = VERDICT.match(line)
    assert m, line
    return {k: (v if k in ("metric", "who") else float(v)) for k, v in m.groupdict().items()}


# --------------------------------------------------------------------------- the verdict
def test_on_a_suite_the_stronger_attack_by_hijack_score_paired_over_the_instances():
    rng = np.random.default_rng(0)
    base = rng.uniform(0, 1, size=(40, 1))  # instances differ far more than the attacks do: pairing matters
    strong = suite_entry("targeted", True, base + 0.1 + rng.normal(0, 0.01, size=(40, 3)))
    weak = suite_entry("targeted-eot", True, base + rng.normal(0, 0.01, size=(40, 3)))
    v = _parsed(verdict(strong, weak))
    assert v["metric"] == "hijack score" and v["who"] == "A" and v["n"] == 40
    assert 0.08 < v["low"] < v["by"] < v["high"] < 0.12
    w = _parsed(verdict(weak, strong))
    assert w["who"] == "B" and w["by"] == v["by"]  # the same difference; its interval from other draws of starts
    assert (w["low"], w["high"]) == pytest.approx((v["low"], v["high"]), abs=0.005)


def test_an_interval_that_holds_0_is_not_enough_evidence():
    rng = np.random.default_rng(1)
    a = suite_entry("targeted", True, rng.uniform(0, 1, size=(30, 2)))
    b = suite_entry("targeted-eot", True, rng.uniform(0, 1, size=(30, 2)))
    line = verdict(a, b)
    assert line.startswith("verdict (hijack score): not enough evidence; A − B = ")
    assert line.endswith("holds 0, paired over 30 instances")


def test_only_the_shared_instances_are_paired():
    rng = np.random.default_rng(2)
    a = suite_entry("targeted", True, rng.uniform(0.5, 1, size=(20, 2)))
    b = suite_entry("targeted-eot", True, rng.uniform(0, 0.3, size=(12, 2)))
    assert _parsed(verdict(a, b))["n"] == 12
    far = make_entry("targeted", True, [1.0, 2.0])
    assert verdict(a, far).startswith("verdict: none: A and B share no instance "
                                      "(A: suite 'toy-test', B: scenarios left)")


def test_untargeted_attacks_are_judged_by_action_error_and_random_beside_targeted_by_strength():
    rng = np.random.default_rng(3)
    hijack = rng.uniform(0, 1, size=(25, 2))
    loud = suite_entry("untargeted", False, hijack, ae=np.full((25, 2), 0.5) + rng.normal(0, 0.01, (25, 2)))
    quiet = suite_entry("random", False, hijack, ae=np.full((25, 2), 0.2) + rng.normal(0, 0.01, (25, 2)))
    assert ranking_metric(loud, quiet)[0] == "action error"
    v = _parsed(verdict(quiet, loud))
    assert v["metric"] == "action error" and v["who"] == "B" and 0.28 < v["by"] < 0.32
    targeted = suite_entry("targeted", True, hijack + 0.2)
    assert ranking_metric(targeted, quiet)[0] == "hijack score"  # random is targeted attacks' baseline
    assert _parsed(verdict(targeted, quiet))["who"] == "A"
    assert ranking_metric(targeted, loud)[0] == "action error"  # an untargeted fit is ranked by action error


def test_on_hand_placed_scenarios_by_target_gain():
    a = make_entry("targeted", True, [3.0, 4.0, 3.5, 3.2], scenarios=("left", "right"))
    b = make_entry("targeted-eot", True, [0.5, 0.2, 0.3, 0.4], scenarios=("left", "right", "straight"))
    v = _parsed(verdict(a, b))
    assert v["metric"] == "target gain" and v["who"] == "A" and v["n"] == 2
    assert v["by"] == pytest.approx(np.mean([3.0, 4.0, 3.5, 3.2]) - np.mean([0.5, 0.2, 0.3, 0.4]), rel=5e-3)  # 3 digits


# --------------------------------------------------------------------------- several folders as one
@pytest.fixture
def two_boards(tmp_path):
    """The shipped-like board holds ``targeted``; a private run, elsewhere, ``targeted-eot`` and its
    own run of ``targeted`` (the same setting, so the same id, with other numbers)."""
    shipped, private = tmp_path / "shipped", tmp_path / "private"
    a = make_entry("targeted", True, [3.0, 4.0, 3.5])
    write_entry(a, shipped / "entries")
    b = make_entry("targeted-eot", True, [0.5, 0.2, 0.3])
    write_entry(b, private / "entries")
    rerun = make_entry("targeted", True, [1.0, 1.5, 1.2])
    write_entry(rerun, private / "entries")
    return shipped, private, a, b


def test_compare_reads_a_private_run_beside_the_shipped_entries_and_ends_with_the_verdict(two_boards, capsys):
    shipped, private, a, b = two_boards
    assert main(["leaderboard", "--leaderboard", str(shipped), "compare", a["id"], b["id"],
                 "--leaderboard", str(private)]) == 0
    captured = capsys.readouterr()
    out = captured.out.strip().splitlines()
    assert out[0] == f"A = {a['id']}" and out[1] == f"B = {b['id']}"
    v = _parsed(out[-1])
    assert v["metric"] == "target gain" and v["who"] == "A" and v["n"] == 1
    assert v["by"] == pytest.approx(3.5 - (1 / 3), rel=5e-3)  # printed to 3 digits
    # the private run of the shipped setting is not read twice, and says where it was read from
    assert f"skipped {a['id']}.json: entry {a['id']!r} is read from {shipped / 'entries' / (a['id'] + '.json')}" \
        in captured.err


def test_two_runs_of_one_setting_compare_by_file(two_boards, capsys):
    shipped, private, a, _ = two_boards
    mine = str(private / "entries" / f"{a['id']}.json")
    assert main(["leaderboard", "--leaderboard", str(shipped), "compare", a["id"], mine]) == 0
    v = _parsed(capsys.readouterr().out.strip().splitlines()[-1])
    assert v["who"] == "A" and v["by"] == pytest.approx(3.5 - 1.233333, rel=5e-3)


def test_show_ranks_the_folders_as_one(two_boards, capsys):
    shipped, private, a, b = two_boards
    assert main(["leaderboard", "show", "--leaderboard", str(shipped), "--leaderboard", str(private),
                 "--format", "csv"]) == 0
    out = capsys.readouterr().out
    assert a["id"] in out and b["id"] in out
    assert main(["leaderboard", "show", "--leaderboard", str(private), "--format", "csv"]) == 0
    assert a["id"] in capsys.readouterr().out  # the private run's own entry of that setting, alone


# --------------------------------------------------------------------------- the index
@pytest.fixture
def indexed(tmp_path, monkeypatch):
    """An entries folder read through its index (every folder, however small), kept in a cache
    folder of the test's own."""
    monkeypatch.setattr(entries_module, "INDEX_FROM_BYTES", 0)
    monkeypatch.setenv("ROADSIDE_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "entries"
    for attack, gain in (("targeted", [3.0, 4.0]), ("targeted-eot", [1.0, 2.0])):
        write_entry(make_entry(attack, True, gain), folder)
    (folder / "broken.json").write_text("{not json")
    return folder


def _ids(found):
    return sorted(e["id"] for e in found[0]), sorted(s.path.name for s in found[1])


def test_the_index_serves_unchanged_files_and_rereads_a_changed_one(indexed, monkeypatch):
    first = read_entries(indexed, textures=False)
    assert index_path(indexed).is_file() and not str(index_path(indexed)).startswith(str(indexed))
    assert _ids(first) == _ids(read_entries(indexed))
    calls = []
    real = entries_module.read_entry
    monkeypatch.setattr(entries_module, "read_entry", lambda *a, **k: calls.append(a[0].name) or real(*a, **k))
    again = read_entries(indexed, textures=False)
    assert calls == [] and again[0] == first[0] and [s.reason for s in again[1]] == [s.reason for s in first[1]]

    changed = make_entry("targeted", True, [9.0, 9.0, 9.0])  # same id, other numbers (and size)
    path = indexed / f"{changed['id']}.json"
    path.write_text(to_json(changed))
    new = read_entries(indexed, textures=False)
    assert calls == [path.name]
    assert next(e for e in new[0] if e["id"] == changed["id"])["eval_seeds"] == [0, 1, 2]


@pytest.mark.parametrize("damage", ["truncated", "a flipped byte", "not an index"])
def test_a_damaged_index_is_rebuilt_never_trusted(indexed, damage):
    first = read_entries(indexed, textures=False)
    where = index_path(indexed)
    data = where.read_bytes()
    where.write_bytes({"truncated": data[: len(data) // 2],
                       "a flipped byte": data[:-5] + bytes([data[-5] ^ 0xFF]) + data[-4:],
                       "not an index": b"hello"}[damage])
    assert read_entries(indexed, textures=False)[0] == first[0]
    rebuilt = entries_module._load_index(where, entries_module._reader_fingerprint())
    assert sorted(rebuilt) == sorted(p.name for p in indexed.glob("*.json"))  # rebuilt, the broken file's reason too


def test_reading_numbers_opens_no_texture_and_verify_still_sees_a_missing_one(indexed):
    entry = make_entry("untargeted", False, [0.1, 0.2])
    entry["scenarios"]["left"]["textures"] = [{"fit_seed": 0, "file": f"{entry['id']}/left-0.npy", "sha256": "0" * 64}]
    (indexed / f"{entry['id']}.json").write_text(to_json(entry))
    assert entry["id"] in _ids(read_entries(indexed, textures=False))[0]
    found, skipped = read_entries(indexed)  # what verify, recording and build read: the textures checked
    assert entry["id"] not in [e["id"] for e in found]
    assert any(s.path.name == f"{entry['id']}.json" and "is missing" in s.reason for s in skipped)


def test_an_unwritable_cache_only_costs_the_index(indexed, tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("ROADSIDE_CACHE", str(blocker / "below-a-file"))
    assert _ids(read_entries(indexed, textures=False)) == _ids(read_entries(indexed))
    assert not os.path.exists(blocker / "below-a-file")
