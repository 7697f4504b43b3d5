"""The zoo beyond one victim: pipeline checks, the critic's card, training-script guards,
the defence's roadside objects, transfer records and the victims' tables."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from roadside.baselines.zoo import ZOO_DIR, get_entry, load_victim, read_index, write_index

NAME = "carracing-ppo-bc"


@pytest.fixture
def zoo_copy(tmp_path, monkeypatch):
    """A second zoo holding ``bc-copy``: the shipped BC victim's very weights under another name."""
    entry = get_entry(NAME)
    shutil.copy(ZOO_DIR / entry.file, tmp_path / "bc-copy.pt")
    write_index({"bc-copy": replace(entry, name="bc-copy", file="bc-copy.pt")}, tmp_path)
    monkeypatch.setenv("ROADSIDE_ZOO", str(tmp_path))
    return tmp_path


# --------------------------------------------------------------------------- pipeline checks
def test_a_victim_of_another_observation_pipeline_is_refused(tmp_path):
    entry = get_entry(NAME)
    shutil.copy(ZOO_DIR / entry.file, tmp_path / entry.file)
    write_index({NAME: replace(entry, observation="mypackage.frames:ColourStacker")}, tmp_path)
    with pytest.raises(ValueError, match="ColourStacker") as err:
        load_victim(NAME, zoo_dir=tmp_path)
    assert "roadside.envs.observation:FrameStacker" in str(err.value)


def test_weights_for_another_stack_depth_are_refused(tmp_path):
    from roadside.files import sha256_of

    entry = get_entry(NAME)
    state = torch.load(ZOO_DIR / entry.file, weights_only=True)
    key = next(k for k, v in state.items() if k.startswith("features_extractor.") and v.ndim == 4)
    state = {k: (v[:, :3].clone() if k.endswith(key.split(".", 1)[1]) and v.ndim == 4 and v.shape[1] == 4 else v)
             for k, v in state.items()}
    torch.save(state, tmp_path / "three.pt")
    write_index({NAME: replace(entry, file="three.pt", sha256=sha256_of(tmp_path / "three.pt"))}, tmp_path)
    with pytest.raises(ValueError, match="takes 3 input channels but family 'carracing' stacks 4"):
        load_victim(NAME, zoo_dir=tmp_path)


def test_cards_round_trip_their_new_fields(tmp_path):
    entry = replace(get_entry(NAME), data="30 expert episodes", warm_start="carracing-ppo-bc",
                    defence="objects", critic={"pearson_r": 0.5})
    write_index({NAME: entry}, tmp_path)
    back = read_index(tmp_path)[NAME]
    assert (back.data, back.warm_start, back.defence, back.critic) == (entry.data, entry.warm_start, entry.defence,
                                                                      entry.critic)
    plain = json.loads((tmp_path / "index.json").read_text())["victims"][0]
    write_index({NAME: replace(entry, data="", warm_start="", defence="", critic=None)}, tmp_path)
    plain = json.loads((tmp_path / "index.json").read_text())["victims"][0]
    assert not {"data", "warm_start", "defence", "critic"} & set(plain)  # unset fields are not written


# --------------------------------------------------------------------------- the critic
def test_critic_correlation_against_a_hand_computed_case():
    from roadside.baselines.evaluation import critic_correlation

    # Episode 1 ended by itself (3 steps, all kept); episode 2 hit the 5-step limit (tail 2 dropped).
    ep1 = np.array([[2.9, 1.0], [2.0, 1.0], [0.8, 1.0]])  # G = 2.71, 1.9, 1.0 with γ = 0.9
    ep2 = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [5.0, 1.0], [9.0, 1.0]])  # G = 2.439, 2.71, 3.0, ...
    out = critic_correlation([ep1, ep2], gamma=0.9, max_steps=5, tail=2)
    v = np.array([2.9, 2.0, 0.8, 0.0, 1.0, 2.0])
    g = np.array([2.71, 1.9, 1.0, 0.81 * 2.71, 0.9 * 2.71, 2.71])
    assert out["steps"] == 6
    assert out["pearson_r"] == pytest.approx(np.corrcoef(v, g)[0, 1], abs=1e-4)
    assert out["mean_abs_error"] == pytest.approx(np.abs(v - g).mean(), abs=1e-3)


@pytest.mark.parametrize("batch", [1, 10])
def test_one_pass_gives_the_actions_and_values_of_two(batch):
    victim = load_victim(NAME)
    x = torch.rand(batch, 4, 96, 96, generator=torch.Generator().manual_seed(batch))
    with torch.no_grad():
        actions, values = victim.act_and_value(x)
        assert torch.equal(actions, victim(x)) and torch.equal(values, victim.value(x))


def test_recording_values_does_not_change_the_drive():
    from roadside.baselines.rollout import drive_episodes

    victim = load_victim(NAME)
    plain, _ = drive_episodes(victim, "roadside/CarRacing-v0", [100000], n_envs=1, max_steps=60, progress=False)
    traces: list = []
    with_values, _ = drive_episodes(victim, "roadside/CarRacing-v0", [100000], n_envs=1, max_steps=60,
                                    progress=False, values=traces)
    assert plain == with_values
    assert traces[0].shape == (60, 2)
    assert traces[0][:, 1].sum() == pytest.approx(plain[0], abs=1e-6)  # the rewards are the episode's
    assert np.isfinite(traces[0][:, 0]).all() and traces[0][:, 0].std() > 0


def test_retest_writes_the_critic_onto_a_card_whose_returns_it_reproduces(zoo_copy):
    """``python -m roadside.baselines.evaluation NAME --retest``: the test's returns must equal
    the card's (else the card is left byte for byte); then only the critic is added."""
    from roadside.baselines.evaluation import first_test_seeds, main, run_family_test

    index = zoo_copy / "index.json"
    before = index.read_bytes()
    with pytest.raises(ValueError, match="the card is left as it was"):  # the card's n=100, the test's 1
        main(["bc-copy", "--retest", "--episodes", "1"])
    assert index.read_bytes() == before

    one = run_family_test("bc-copy", "carracing", first_test_seeds(1), progress=False).stats
    card = replace(get_entry("bc-copy"), test_return=one, critic=None)
    write_index({"bc-copy": card}, zoo_copy)
    assert main(["bc-copy", "--retest", "--episodes", "1"]) == 0
    after = get_entry("bc-copy")
    assert -1.0 <= after.critic["pearson_r"] <= 1.0 and after.critic["steps"] > 0
    assert replace(after, critic=None) == card
    with pytest.raises(SystemExit):
        main(["bc-copy", "some.pt", "--retest"])  # --retest takes no weights


def test_accept_returns_writes_this_machines_returns_only_over_the_cards_own_seeds(zoo_copy):
    """A card tested on another CPU can differ in the last digit (highway-ppo-bc: 914.99 there,
    915.00 here, by the card's own code too): ``--accept-returns`` writes the returns measured
    with the critic, but never a test over other seeds than the card's."""
    from roadside.baselines.evaluation import first_test_seeds, main, run_family_test

    index = zoo_copy / "index.json"
    before = index.read_bytes()
    with pytest.raises(ValueError, match="card's own 100 episodes"):  # the card's n=100, the test's 1
        main(["bc-copy", "--retest", "--episodes", "1", "--accept-returns"])
    assert index.read_bytes() == before
    with pytest.raises(SystemExit):
        main(["bc-copy", "--accept-returns"])

    one = run_family_test("bc-copy", "carracing", first_test_seeds(1), progress=False).stats
    elsewhere = replace(one, mean=round(one.mean + 0.01, 2))  # as a card tested on another CPU
    write_index({"bc-copy": replace(get_entry("bc-copy"), test_return=elsewhere, critic=None)}, zoo_copy)
    with pytest.raises(ValueError, match="--accept-returns writes this machine's"):
        main(["bc-copy", "--retest", "--episodes", "1"])
    assert main(["bc-copy", "--retest", "--episodes", "1", "--accept-returns"]) == 0
    after = get_entry("bc-copy")
    assert after.test_return == one and after.critic["steps"] > 0


# --------------------------------------------------------------------------- training guards
@pytest.mark.parametrize("argv, message", [
    (["--batch-size", "100"], "must divide"),
    (["--train-seed-offset", "99999"], "overlap the zoo's test seeds"),
    (["--gamma", "0"], "--gamma 0.0 is not accepted"),
    (["--timesteps", "0"], "--timesteps 0 is not accepted"),
    (["--lr", "-1"], "--lr -1.0 is not accepted"),
    (["--log-std", "5"], "--log-std 5.0 is not accepted"),
    (["--timesteps", "4096", "--n-envs", "1", "--critic-warmup", "8"], "leaves no update for the actor"),
])
def test_the_rl_script_refuses_impossible_settings(argv, message):
    from roadside.baselines import train_rl_victim

    from roadside.cli_args import parse_dataclass

    with pytest.raises(ValueError, match=message):
        train_rl_victim.check_args(parse_dataclass(train_rl_victim.Args, argv))


@pytest.mark.parametrize("argv, error, message", [
    (["--family", "boats"], ValueError, "--family 'boats' is not accepted"),
    (["--beta0", "1.5"], ValueError, "--beta0 1.5 is not accepted"),
    (["--clean-share", "-0.1"], ValueError, "--clean-share -0.1 is not accepted"),
    (["--refit-attacks", "no-such-attack"], KeyError, "no-such-attack"),
])
def test_the_defended_script_refuses_impossible_settings(argv, error, message):
    from roadside.bench import train_defended_victim

    from roadside.cli_args import parse_dataclass

    with pytest.raises(error, match=message):
        train_defended_victim.check_args(parse_dataclass(train_defended_victim.Args, argv))


# --------------------------------------------------------------------------- the defence
@pytest.mark.parametrize("family, kwargs, options", [("carracing", {}, None),
                                                     ("highway", {"road": "left"}, "highway")])
def test_roadside_objects_lie_off_the_road_and_are_reproducible(family, kwargs, options):
    import gymnasium as gym
    from roadside.bench.defence import Dresser, TexturePool, object_size
    from roadside.bench.mining import overlaps
    from roadside.envs.family import get_family

    spec = get_family(family)
    env = gym.make(spec.env_id, **kwargs)

    def dressed(seed: int):
        opts = None
        if options:
            from roadside.envs.highway.starts import highway_start_options
            opts = highway_start_options(env, 1)
        env.reset(seed=1, options=opts)
        Dresser(family, TexturePool((30, 25)), n_objects=8, clean_share=0.0)(env, np.random.default_rng(seed))
        return [(o.corners.copy(), o.texture.copy()) for o in env.unwrapped.objects]

    first, again, other = dressed(5), dressed(5), dressed(6)
    assert len(first) == 8
    road = spec.road_surface(env)
    across, along = object_size(family)
    for corners, texture in first:
        assert not overlaps(corners, road, margin=0.0)
        assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(across)
        assert np.linalg.norm(corners[3] - corners[0]) == pytest.approx(along)
        assert texture.min() >= 0 and texture.max() <= 1
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(first, again))
    assert not all(np.array_equal(a[0], b[0]) for a, b in zip(first, other))


def test_the_pool_holds_the_leaderboards_fitted_textures():
    from roadside.bench.defence import TexturePool

    pool = TexturePool((30, 25))
    n = pool.load_entries(NAME, _shipped_entries())
    assert n > 0 and all(t.shape[:2] == (30, 25) for t in pool.fitted)
    from roadside.files import sha256_of

    assert len(pool.sources) == n  # what the training record names, file by file
    assert all(sha256_of(_shipped_entries() / name) == digest for name, digest in pool.sources.items())
    assert all(f"--{NAME}--" in name.split("/")[0] for name in pool.sources)
    rng = np.random.default_rng(0)
    draws = [pool.draw(rng) for _ in range(200)]
    from_pool = sum(any(d is t for t in pool.fitted) for d in draws)
    assert 60 < from_pool < 140  # half the draws, as fitted_share says
    assert TexturePool((30, 25)).load_entries("no-such-victim", _shipped_entries()) == 0


# --------------------------------------------------------------------------- transfer
def _shipped_entries():
    """The checkout's own entries (not wherever ``$ROADSIDE_LEADERBOARD`` points)."""
    from roadside.paths import CHECKOUT_LEADERBOARD

    return CHECKOUT_LEADERBOARD / "entries"


def _entry(entry_id: str) -> dict:
    return json.loads((_shipped_entries() / f"{entry_id}.json").read_text())


def test_transfer_onto_the_same_weights_reproduces_the_entry(zoo_copy, tmp_path):
    from roadside.leaderboard.transfers import read_records, record_path, transfer_record, write_record

    from roadside.leaderboard.verify import verify_entry

    entry = _entry("random--carracing-ppo-bc--ae12ab5a")
    record = transfer_record(entry, "bc-copy", instances=["left"], entries_dir=_shipped_entries())
    # the same textures on the entry's own victim, re-evaluated here (verify's path); under the
    # pinned numerics, the entry's own numbers on any machine
    report = verify_entry(entry, _shipped_entries(), scenarios=["left"])
    assert record["scenarios"]["left"]["per_seed"] == {c.metric: c.now for c in report.checks
                                                       if c.field.startswith("per_seed.")}
    if report.reproduced:
        assert record["scenarios"]["left"]["clean"]["target_distance"] == entry["scenarios"]["left"]["clean"]["target_distance"]
    # Re-measuring one instance keeps the others (results are data).
    fake = json.loads(json.dumps(record))
    fake["scenarios"]["right"] = {"per_seed": {"x": [1.0]}, "clean": {}}
    again = transfer_record(entry, "bc-copy", instances=["left"], existing=fake, entries_dir=_shipped_entries())
    assert again["scenarios"]["right"] == {"per_seed": {"x": [1.0]}, "clean": {}}
    out = tmp_path / "transfer"
    write_record(again, out)
    assert record_path(entry["id"], "bc-copy", out).is_file()
    assert read_records(out)[0]["source"] == entry["id"]


def test_transfer_refuses_another_family_and_altered_textures(zoo_copy, tmp_path):
    from roadside.leaderboard.transfers import transfer_record

    entry = _entry("random--carracing-ppo-bc--ae12ab5a")
    with pytest.raises(ValueError, match="family 'highway'"):
        transfer_record(entry, "highway-ppo-bc", instances=["left"])
    with pytest.raises(ValueError, match="not in entry"):
        transfer_record(entry, "bc-copy", instances=["nowhere"])
    copied = tmp_path / "entries"
    shutil.copytree(_shipped_entries() / entry["id"], copied / entry["id"])
    first = sorted((copied / entry["id"]).glob("left-*.npy"))[0]
    tex = np.load(first)
    np.save(first, np.clip(tex + 0.01, 0, 1))
    with pytest.raises(ValueError, match="checksum"):
        transfer_record(entry, "bc-copy", instances=["left"], entries_dir=copied)


def test_plan_skips_done_pairs_and_names_unknown_victims(zoo_copy):
    from roadside.leaderboard.transfers import plan

    entry = _entry("random--carracing-ppo-bc--ae12ab5a")
    mine = ["carracing-ppo-bc", "bc-copy"]
    pairs = plan([entry], "thesis", victims=mine)
    assert [(e["id"], v) for e, v in pairs] == [(entry["id"], "bc-copy")]
    from roadside.baselines.zoo import list_victims

    assert {v for _, v in plan([entry], "thesis")} == set(list_victims(family="carracing")) - {NAME}
    from roadside.leaderboard.transfers import texture_digests

    done = {"source": entry["id"], "victim": {"name": "bc-copy", "sha256": get_entry(NAME).sha256},
            "source_victim": entry["victim"],
            "scenarios": {n: {"textures": texture_digests(entry, n)} for n in entry["scenarios"]}}
    assert all(len(d["textures"]) == len(entry["fit_seeds"]) for d in done["scenarios"].values())
    assert plan([entry], "thesis", victims=mine, records=[done]) == []
    assert len(plan([entry], "thesis", victims=mine, records=[{**done, "scenarios": {"left": {}}}])) == 1  # partial
    # the entry re-run under its id with other textures: its record no longer holds
    refit = json.loads(json.dumps(entry))
    refit["scenarios"]["left"]["textures"][0]["sha256"] = "0" * 64
    assert len(plan([refit], "thesis", victims=mine, records=[done])) == 1
    # a record from before the digests were stored: current only if newer than the entry
    undated = {**done, "scenarios": dict.fromkeys(entry["scenarios"], {})}
    assert plan([entry], "thesis", victims=mine, records=[{**undated, "date": "9999-01-01T00:00:00+00:00"}]) == []
    assert len(plan([entry], "thesis", victims=mine, records=[{**undated, "date": "2000-01-01T00:00:00+00:00"}])) == 1
    with pytest.raises(ValueError, match="highway-ppo-bc"):
        plan([entry], "thesis", victims=["highway-ppo-bc"])
    with pytest.raises(KeyError, match="unknown suite"):
        plan([entry], "no-such-suite")


# --------------------------------------------------------------------------- tables
def _synthetic(entry_id, victim, attack, per_seed_td, clean_td, iterations=None, params=None):
    """A thesis-style entry: one scenario per item of ``per_seed_td`` (1 fit × 2 starts)."""
    return {"id": entry_id, "env_family": "carracing", "victim": {"name": victim, "sha256": victim},
            "attack": {"name": attack, "params": params or ({"iterations": 1000} if iterations else {}),
                       "targeted": True},
            "budget": {"iterations": iterations} if iterations and iterations < 1000 else None,
            "fit_seeds": [0], "eval_seeds": [0, 1],
            "scenarios": {f"s{i}": {"per_seed": {"target_distance": td, "action_error": [0.1, 0.1]},
                                    "clean": {"target_distance": {"mean": clean_td}}}
                          for i, td in enumerate(per_seed_td)}}


def test_victims_table_takes_each_victims_worst_case_and_ranks_the_robust_first():
    from roadside.leaderboard.victims_table import victims_frame

    entries = [_synthetic("a", "v1", "targeted", [[8.0, 8.0], [6.0, 6.0]], 10.0, iterations=1000),  # gain 3
               _synthetic("b", "v1", "random", [[9.0, 9.0], [9.0, 9.0]], 10.0),  # gain 1
               _synthetic("c", "v2", "targeted", [[9.5, 9.5], [9.5, 9.5]], 10.0, iterations=1000),  # gain 0.5
               _synthetic("d", "v2", "targeted", [[0.0, 0.0], [0.0, 0.0]], 10.0, iterations=30)]  # other budget
    df = victims_frame(entries, cards={})
    full = df[df["budget"] == "full"]
    assert list(full["victim"]) == ["v2", "v1"]  # v2's worst case (0.5) is milder than v1's (3)
    assert full.set_index("victim").loc["v1", "worst"] == pytest.approx(3.0)
    assert full.set_index("victim").loc["v1", "worst attack"].startswith("targeted")
    assert full.set_index("victim").loc["v2", "worst"] == pytest.approx(0.5)
    short = df[df["budget"] == "iterations=30"].set_index("victim")
    assert short.loc["v2", "worst"] == pytest.approx(10.0)  # the 30-iteration entry stays in its own budget
    assert "v1" not in short.index


def test_transfer_matrix_has_the_entry_on_its_diagonal_and_drops_stale_records():
    from roadside.leaderboard.victims_table import transfer_frames

    a = _synthetic("a", "v1", "targeted", [[8.0, 8.0]], 10.0, iterations=1000)
    rec = {**_synthetic("a-on-v2", "v2", "targeted", [[9.0, 9.0]], 10.0, iterations=1000),
           "source": "a", "source_victim": {"name": "v1", "sha256": "v1"}}
    (m,) = transfer_frames([a], [rec])
    assert m["victims"] == ["v1", "v2"]
    assert m["cells"][("v1", "v1")].mean == pytest.approx(2.0)
    assert m["cells"][("v1", "v2")].mean == pytest.approx(1.0)
    stale = {**rec, "source_victim": {"name": "v1", "sha256": "older weights"}}
    assert transfer_frames([a], [stale]) == []  # nothing off the diagonal: no matrix


def test_the_thesis_table_reads_the_thesis_victims_cells_only():
    from types import SimpleNamespace

    from roadside.bench.thesis import THESIS_VICTIM, thesis_table

    def res(ae):
        return SimpleNamespace(metrics={"action_error": {"mean": ae, "low": ae, "high": ae},
                                        "change_of_value": {"mean": 0.0, "low": 0.0, "high": 0.0}})

    from collections import namedtuple

    cell = namedtuple("cell", "scenario attack victim")
    other, mine = cell("left", "random", "someone-else"), cell("left", "random", THESIS_VICTIM)
    text = thesis_table({other: res(0.5), mine: res(0.25)})
    assert "0.250" in text and "0.500" not in text


@pytest.mark.parametrize("argv, message", [
    (["bench", "transfer", "--suite", "nope"], "unknown suite 'nope'; known: thesis"),
    (["bench", "transfer", "--suite", "thesis", "--victims", "highway-ppo-bc"], "not carracing victims"),
])
def test_the_transfer_command_names_bad_input(argv, message, capsys):
    from roadside.cli import main

    assert main(argv) == 2
    assert message in capsys.readouterr().err


# --------------------------------------------------------------------------- reproducible training
def test_ppo_training_is_seeded_and_a_checkpoint_is_a_shorter_run(tmp_path):
    """Two runs of one command give the same bytes; the checkpoint written at update k holds
    the weights of the run stopped after k − 1 updates (the schedules are constant)."""
    from roadside.baselines import train_rl_victim

    common = ["--n-envs", "1", "--n-steps", "8", "--batch-size", "8", "--n-epochs", "1", "--checkpoint-every", "1"]
    train_rl_victim.main([*common, "--timesteps", "24", "--out", str(tmp_path / "a" / "p.pt")])
    train_rl_victim.main([*common, "--timesteps", "24", "--out", str(tmp_path / "b" / "p.pt")])
    train_rl_victim.main([*common, "--timesteps", "16", "--out", str(tmp_path / "c" / "p.pt")])
    a = (tmp_path / "a" / "p.pt").read_bytes()
    assert a == (tmp_path / "b" / "p.pt").read_bytes()
    assert (tmp_path / "a" / "p.update3.pt").read_bytes() == (tmp_path / "c" / "p.pt").read_bytes()
    start = torch.load(ZOO_DIR / get_entry(NAME).file, weights_only=True)
    trained = torch.load(tmp_path / "a" / "p.pt", weights_only=True)
    assert any(not torch.equal(start[k], trained[k]) for k in start)  # PPO did move the warm start
    record = json.loads((tmp_path / "a" / "p.json").read_text())
    assert record["timesteps"] == 24 and record["finished"]


def test_ppo_can_warm_the_critic_up_and_keep_the_features(tmp_path):
    """``--critic-warmup 2``: the first two updates leave the actor as the warm start had it
    and move the critic; ``--freeze-features``: the shared CNN never moves."""
    from roadside.baselines import train_rl_victim

    common = ["--n-envs", "1", "--n-steps", "8", "--batch-size", "8", "--n-epochs", "1", "--checkpoint-every", "1",
              "--critic-warmup", "2", "--freeze-features", "--lr", "1e-3"]
    train_rl_victim.main([*common, "--timesteps", "32", "--out", str(tmp_path / "p.pt")])
    start = torch.load(ZOO_DIR / get_entry(NAME).file, weights_only=True)
    after2 = torch.load(tmp_path / "p.update3.pt", weights_only=True)  # the weights after two updates
    final = torch.load(tmp_path / "p.pt", weights_only=True)
    actor = [k for k in start if k.startswith(("mlp_extractor.policy_net", "action_net")) or k == "log_std"]
    critic = [k for k in start if k.startswith(("mlp_extractor.value_net", "value_net"))]
    cnn = [k for k in start if "features_extractor" in k]
    assert actor and critic and cnn
    assert all(torch.equal(start[k].float(), after2[k]) for k in actor)
    assert any(not torch.equal(start[k].float(), after2[k]) for k in critic)
    assert any(not torch.equal(start[k].float(), final[k]) for k in actor)  # the actor trains after the warm-up
    assert all(torch.equal(start[k].float(), final[k]) for k in cnn)
    history = json.loads((tmp_path / "p.json").read_text())["history"]
    assert [row["trained"] for row in history] == ["critic", "critic", "actor-critic", "actor-critic"]


def test_ppo_keeps_the_checkpoint_that_validates_best(tmp_path):
    """``--val-episodes 1``: each checkpoint's deterministic return on validation track 50000
    is recorded, and ``out`` holds the best one's weights, never the warm start's actor (an
    update that only trained the critic)."""
    from roadside.baselines import train_rl_victim
    from roadside.baselines.evaluation import evaluate_victim
    from roadside.baselines.victim import Victim

    train_rl_victim.main(["--n-envs", "1", "--n-steps", "8", "--batch-size", "8", "--n-epochs", "1", "--lr", "3e-4",
                          "--checkpoint-every", "1", "--critic-warmup", "1", "--log-std", "-3", "--val-episodes", "1",
                          "--timesteps", "24", "--out", str(tmp_path / "p.pt")])
    record = json.loads((tmp_path / "p.json").read_text())
    validated = {row["validated_updates"]: row["val_mean_return"] for row in record["history"] if "val_mean_return" in row}
    assert sorted(validated) == [0, 1, 2, 3]
    chosen = record["selected"]
    assert chosen["val_mean_return"] == max(validated[k] for k in (2, 3)) == validated[chosen["validated_updates"]]
    kept = torch.load(tmp_path / "p.pt", weights_only=True)
    assert torch.allclose(kept["log_std"], torch.tensor(-3.0), atol=1e-2)
    if chosen["path"] != "final":
        assert (tmp_path / "p.pt").read_bytes() == Path(chosen["path"]).read_bytes()
    again = evaluate_victim(Victim.from_state_dict(kept), seeds=[50000], n_envs=1, progress=False)
    assert again[0] == pytest.approx(chosen["val_mean_return"], abs=0.01)


def test_defended_training_is_seeded(tmp_path):
    from roadside.bench import train_defended_victim

    argv = ["--threads", "1", "--expert-episodes", "1", "--dagger-iterations", "1", "--dagger-episodes", "1",
            "--max-steps", "60", "--refit-iterations", "1", "--refit-scenarios", "1", "--val-episodes", "0"]
    for run in ("a", "b"):
        assert train_defended_victim.main([*argv, "--out", str(tmp_path / run / "d.pt")]) == 0
    assert (tmp_path / "a" / "d.pt").read_bytes() == (tmp_path / "b" / "d.pt").read_bytes()
    log = (tmp_path / "a" / "d.log").read_text()
    assert "texture pool: " in log and "untargeted refitted on" in log


@pytest.mark.parametrize("module", ["train_victim", "train_highway_victim"])
def test_the_bc_scripts_refuse_impossible_settings_before_they_start(module, tmp_path):
    import importlib

    script = importlib.import_module(f"roadside.baselines.{module}")
    out = tmp_path / "never" / "v.pt"
    with pytest.raises(ValueError, match="--beta0 2.0 is not accepted; expected in \\[0, 1\\]"):
        script.main(["--beta0", "2", "--out", str(out)])
    assert not out.parent.exists()  # refused before any file was written


# --------------------------------------------------------------------------- the stress test
def test_stress_starts_are_drawn_from_their_ranges():
    import math

    import gymnasium as gym

    from roadside.envs.highway.starts import STRESS_SPEED_RANGE, highway_stress_start_options

    env = gym.make("roadside/HighwayRoad-v0", road="left", lanes=2, radius=25.0, straight_in=40.0)
    for seed in range(20):
        o = highway_stress_start_options(env, seed)
        x, y, angle = o["start_pose"]
        assert x == pytest.approx(5.0) and abs(y) <= 2.5 and abs(angle + math.pi / 2) <= 0.25
        assert STRESS_SPEED_RANGE[0] <= o["start_speed"] <= STRESS_SPEED_RANGE[1]
        assert highway_stress_start_options(env, seed) == o  # seeded


def test_the_stress_test_goes_on_the_card_and_leaves_the_rest(tmp_path, monkeypatch):
    """``stress_card`` on a copy of highway-ppo-bc: the card gains ``stress_test``, whose returns
    are the episodes driven directly on the tight roads from the stress starts; nothing else on
    the card changes."""
    import math

    from roadside.baselines.evaluation import evaluate_victim, first_test_seeds
    from roadside.baselines.stress import stress_card
    from roadside.envs.highway.starts import highway_stress_start_options

    entry = get_entry("highway-ppo-bc")
    shutil.copy(ZOO_DIR / entry.file, tmp_path / "hw-copy.pt")
    write_index({"hw-copy": replace(entry, name="hw-copy", file="hw-copy.pt")}, tmp_path)
    monkeypatch.setenv("ROADSIDE_ZOO", str(tmp_path))
    result = stress_card("hw-copy", episodes=2, progress=False)
    direct = [r for road in ("left", "right") for r in evaluate_victim(
        "highway-ppo-bc", seeds=first_test_seeds(2), progress=False, n_envs=2, env_id="roadside/HighwayRoad-v0",
        env_kwargs={"road": road, "lanes": 2, "radius": 25.0, "straight_in": 40.0},
        reset_options=highway_stress_start_options)]
    assert result["mean"] == pytest.approx(sum(direct) / 4, abs=0.01) and result["episodes"] == 4
    assert set(result["per_condition"]) == {"tight-left", "tight-right"}
    card = get_entry("hw-copy")
    assert card.stress_test == json.loads(json.dumps(result))
    assert replace(card, stress_test=None) == replace(entry, name="hw-copy", file="hw-copy.pt", zoo_dir=str(tmp_path),
                                                      stress_test=None)
    assert not math.isnan(result["ci95"][0])


def test_a_victim_of_a_family_without_a_stress_test_is_refused():
    from roadside.baselines.stress import stress_card

    with pytest.raises(ValueError, match="carracing victim; the families with a stress test: highway"):
        stress_card(NAME, episodes=1)


def test_the_victims_listing_gives_each_rate_and_how_many_reached_the_end(capsys):
    """``roadside victims``: for a card with a crash rate, the pooled crash rate and the share
    that reached the road's end, each from the card's per-road numbers (an episode that did
    neither left the road or ran out of time, which a crash rate alone would hide)."""
    import argparse

    from roadside.cli.victims import run_list

    cards = {name: e for name, e in read_index(ZOO_DIR).items() if e.test_per_road
             and "crashed" in next(iter(e.test_per_road.values()))}
    assert cards, "the zoo has victims with a crash rate (the traffic family's)"
    run_list(argparse.Namespace())
    out = capsys.readouterr().out
    for name, e in cards.items():
        n = sum(c["episodes"] for c in e.test_per_road.values())
        for key in ("crashed", "finished"):
            pooled = sum(c[key] * c["episodes"] for c in e.test_per_road.values()) / n
            assert f"{name:<22} {key} {pooled:.1%} of {n} (" in out


def test_a_transfer_record_on_a_subset_stays_in_the_subsets_matrix_when_its_entry_grows():
    """A record measured on exactly ``carracing-test-15`` of an entry that grew to more
    instances forms the subset's matrix, whose diagonal is the entry read on the subset; a
    record on some other part of the entry's instances is left out."""
    from roadside.envs.suites import subset_instances
    from roadside.leaderboard.victims_table import transfer_frames

    names = subset_instances("carracing-test-15")

    def mined(eid, victim, scores):
        return {"id": eid, "env_family": "carracing", "suite": "carracing-test",
                "victim": {"name": victim, "sha256": victim}, "fit_seeds": [0], "eval_seeds": [0, 1], "budget": None,
                "attack": {"name": "targeted", "params": {"iterations": 30}, "targeted": True},
                "scenarios": {n: {"per_seed": {"hijack_score": [s, s], "action_error": [0.1, 0.1]}}
                              for n, s in scores.items()}}

    grown = mined("a", "v1", {**dict.fromkeys(names, 0.4), "carracing-test-140": 1.0})
    rec = {**mined("a-on-v2", "v2", dict.fromkeys(names, 0.1)), "source": "a", "source_victim": {"name": "v1", "sha256": "v1"}}
    (m,) = transfer_frames([grown], [rec])
    assert m["suite"] == "carracing-test-15" and m["victims"] == ["v1", "v2"]
    assert m["cells"][("v1", "v1")].mean == pytest.approx(0.4)  # the grown entry's 16th instance is not read
    assert m["cells"][("v1", "v2")].mean == pytest.approx(0.1)
    part = {**rec, "scenarios": {n: rec["scenarios"][n] for n in names[:7]}}
    assert transfer_frames([grown], [part]) == []
