"""Env families: the registry, what every built-in family declares, and a new family added as
one module plus its data — the toy family of ``tests/toy_family.py``, which implements the
env interface itself (no shipped env under it): registered, its victim trained by the
family's own course and carded in a zoo, its suite mined through the generic path
``scripts/mine_suites.py`` takes, and benchmark cells run on the mined instances."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from roadside.envs.family import Family, get_family, list_families, register_family, unregister_family
from roadside.envs.scenarios import list_scenarios


def test_builtin_families_are_registered_and_unknown_names_list_them():
    assert list_families()[:2] == ["carracing", "highway"]
    assert get_family("carracing").env_id == "roadside/CarRacing-v0"
    assert set(list_scenarios(family="highway")) == {"highway-straight", "highway-left", "highway-right"}
    with pytest.raises(KeyError, match="unknown env family 'karting'; known: carracing, highway"):
        get_family("karting")


def test_a_family_needs_a_valid_name_and_a_second_registration_must_say_replace():
    with pytest.raises(ValueError, match="family name 'Bad Name' is not accepted"):
        Family(name="Bad Name", env_id="x", warmup_driver=object, road_quads=len)
    fam = get_family("highway")
    with pytest.raises(ValueError, match="already registered"):
        register_family(Family(name="highway", env_id="other/Env-v0", warmup_driver=object, road_quads=len))
    assert register_family(fam) is fam  # the same family again: a no-op
    with pytest.raises(ValueError, match="cannot be imported"):
        Family(name="broken", env_id="x", warmup_driver="no.such.module:Driver", road_quads=len).make_driver(1.0)


def test_registered_scenarios_join_the_registry_and_bad_files_are_named(tmp_path):
    import dataclasses

    from roadside.envs.scenarios import (
        get_scenario,
        list_scenarios,
        load_scenario_file,
        register_scenario,
        unregister_scenario,
    )

    moved = dataclasses.replace(get_scenario("left"), name="left-copy")
    try:
        register_scenario(moved)
        assert "left-copy" in list_scenarios(family="carracing") and get_scenario("left-copy") == moved
        with pytest.raises(ValueError, match="already registered"):
            register_scenario(dataclasses.replace(moved, track_seed=7))
    finally:
        unregister_scenario("left-copy")
    assert "left-copy" not in list_scenarios()
    with pytest.raises(KeyError, match="unknown env family 'nowhere'"):
        register_scenario(dataclasses.replace(moved, name="x", family="nowhere"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=f"scenario file {bad} cannot be read"):
        load_scenario_file(bad)
    bad.write_text(json.dumps({"scenarios": [{"name": "half"}]}))
    with pytest.raises(ValueError, match="scenario 'half' is malformed"):
        load_scenario_file(bad)


def test_a_scenario_file_given_by_path_reaches_the_grid_workers(tmp_path, monkeypatch, capsys):
    """``--scenario-file`` registers a file's scenarios through ``$ROADSIDE_SCENARIOS``, which
    the grid's spawned worker processes inherit; a bad file is refused before any work."""
    import dataclasses
    import os

    from roadside.cli import main
    from roadside.envs.scenarios import SCENARIOS_VARIABLE, forget_files, get_scenario, list_scenarios

    s = dataclasses.asdict(get_scenario("left"))
    s.pop("_cache")
    s["name"] = "left-from-file"
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"scenarios": [s]}))
    monkeypatch.delenv(SCENARIOS_VARIABLE, raising=False)
    try:
        assert main(["scenarios", "--scenario-file", str(path), "--family", "carracing"]) == 0
        assert "left-from-file" in capsys.readouterr().out
        assert os.environ[SCENARIOS_VARIABLE] == str(path.resolve())
        assert "left-from-file" in list_scenarios()
    finally:
        monkeypatch.delenv(SCENARIOS_VARIABLE, raising=False)
        forget_files()
    assert "left-from-file" not in list_scenarios()
    (tmp_path / "bad.json").write_text("[]")
    assert main(["bench", "--scenario-file", str(tmp_path / "bad.json")]) == 2
    assert "expected an object with a 'scenarios' list" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["carracing", "highway"])
def test_every_builtin_family_is_complete(name):
    """What every family must provide resolves: a driver that acts, a road surface of convex
    polygons, the stacker, a default victim of the family, its world model, its scenarios."""
    from roadside.attacks.worldmodel import list_world_models
    from roadside.baselines.zoo import get_entry
    from roadside.envs.scenarios import get_scenario

    fam = get_family(name)
    assert get_entry(fam.default_victim).family == name
    assert fam.world_model in list_world_models()
    [first, *_] = list_scenarios(family=fam.name)
    scenario = get_scenario(first)
    env = scenario.make_env()
    views = scenario.start(env)
    action = fam.make_driver(scenario.warmup_speed).act(env)
    assert np.asarray(action).shape == (3,)
    quads = fam.road_surface(env)
    assert quads.ndim == 3 and quads.shape[2] == 2 and len(quads) >= 1 and np.isfinite(quads).all()
    assert scenario.stacker(views).observation().shape == (4, 96, 96)


@pytest.mark.parametrize("name", ["carracing", "highway"])
def test_every_builtin_family_declares_its_suites_course_and_road_frames(name):
    """The family-specific parts the generic code asks for resolve and make sense: its
    hand-placed suite and scenarios, its mined suites (shipped, of this family), its miner and
    rules, its training course, its road frames."""
    from roadside.envs.family import resolve
    from roadside.envs.suites import get_suite, hand_placed_suite, list_suites

    fam = get_family(name)
    assert hand_placed_suite(name) == fam.hand_placed_suite
    assert get_suite(fam.hand_placed_suite).scenarios == fam.hand_placed
    assert [get_scenario_family(s) for s in fam.hand_placed] == [name] * len(fam.hand_placed)
    for suite, spec in fam.mined_suites().items():
        assert suite in list_suites() and get_suite(suite).family == name and get_suite(suite).split == spec.split
    assert callable(fam.make_miner()) and fam.make_rules() is not None
    assert callable(resolve(fam.training_course, "training_course"))
    assert fam.title and fam.miner_victim() == fam.default_victim
    scenario_env = _scenario_env(fam.hand_placed[0])
    centre, ahead, half = fam.road_frames_of(scenario_env)
    assert centre.shape[1] == ahead.shape[1] == 2 and len(centre) == len(ahead) == len(half) > 1
    assert (np.asarray(half) > 0).all()


def get_scenario_family(name: str) -> str:
    from roadside.envs.scenarios import get_scenario

    return get_scenario(name).family


def _scenario_env(name: str):
    from roadside.envs.scenarios import get_scenario

    scenario = get_scenario(name)
    env = scenario.make_env()
    env.reset(seed=scenario.track_seed)
    return env


@pytest.mark.parametrize("suite", ["carracing-test", "highway-dev"])
def test_the_generic_suite_path_writes_the_shipped_documents_bytes(suite, monkeypatch, tmp_path):
    """``mine_suite`` + ``write_suite`` (what ``scripts/mine_suites.py`` runs) around a miner
    that returns the shipped instances and rejections: the very bytes of the shipped file,
    so the header (family, split, victim, seed key, rules) comes from the family as it did."""
    import dataclasses

    from roadside.bench.mining import mine_suite, write_suite
    from roadside.envs.suites import SUITES_DIR

    shipped = (SUITES_DIR / f"{suite}.json").read_text()
    data = json.loads(shipped)

    def replay(name, seeds, per_kind, victim, rules, log, progress):
        assert (name, list(seeds)[:1], per_kind) == (suite, [data[fam.mining_seed_key][0]], data["per_kind"])
        log.update(data["rejected"])
        return data["scenarios"]

    fam = dataclasses.replace(get_family(data["family"]), miner=replay, suites_dir=tmp_path)
    path = write_suite(mine_suite(fam, suite, victim=object(), log=None), fam)
    assert path == tmp_path / f"{suite}.json"
    assert path.read_text() == shipped
    with pytest.raises(ValueError, match=f"suite 'nope' is not a mined suite of family '{fam.name}'; declared: {fam.name}-dev"):
        mine_suite(fam, "nope", victim=object())


def test_registration_order_orders_families_and_titles_name_them():
    from roadside.envs.family import default_family, family_order, family_title

    assert default_family() == "carracing"
    assert sorted(["unknown-b", "highway", "unknown-a", "carracing"], key=family_order) == [
        "carracing", "highway", "unknown-a", "unknown-b"]
    assert (family_title("carracing"), family_title("highway"), family_title("unknown")) == (
        "CarRacing", "Highway", "unknown")
    minimal = Family(name="minimal", env_id="x/Y-v0", warmup_driver=object, road_quads=len)
    assert minimal.title == "minimal" and minimal.suites == () and minimal.references() == {
        "warmup_driver": object, "road_quads": len, "observation": "roadside.envs.observation:FrameStacker"}
    with pytest.raises(ValueError, match="family 'minimal' mines no suites: its miner is not set"):
        minimal.make_miner()
    with pytest.raises(ValueError, match="has no road frames"):
        minimal.road_frames_of(None)


# --------------------------------------------------------------------------- a family from one module
@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The toy family registered with its data in a temporary folder; its victim trained by
    the family's course (BC, 60 steps) and added to a zoo there with its card; its dev suite
    mined by the generic path and written to the family's suite folder."""
    import toy_family

    from roadside.baselines import dagger
    from roadside.baselines.evaluation import add_victim
    from roadside.bench.mining import mine_suite, write_suite
    from roadside.envs.scenarios import forget_files

    root = tmp_path_factory.mktemp("toy")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROADSIDE_ZOO", str(root / "zoo"))
        family = toy_family.register(root / "suites")
        try:
            weights = root / "victim" / "toy-victim.pt"
            args = dagger.DaggerArgs(env_id=toy_family.ENV_ID, seed=0, expert_episodes=2, dagger_iterations=0,
                                     bc_epochs=6, batch_size=16, max_steps=80, val_episodes=0, threads=1,
                                     out=str(weights))
            assert dagger.run(args, family.make_course, "toy_family", []) == 0
            card = add_victim("toy-victim", weights, json.loads(weights.with_suffix(".json").read_text()),
                              family="toy", episodes=2, zoo_dir=root / "zoo", data="2 expert episodes, BC only")
            suite = write_suite(mine_suite("toy", "toy-dev", log=None))
            forget_files()
            yield SimpleNamespace(module=toy_family, family=family, card=card, suite=suite, weights=weights)
        finally:
            unregister_family("toy")
            forget_files()


def test_the_toy_env_implements_the_interface_and_draws_objects_as_the_attacks_composite(toy):
    """The env of a family from scratch: seeded starts, a start pose, the agent state, the
    camera, pickling; the object the env draws is what the attacks' composite draws."""
    import pickle

    from roadside.attacks.window import composite_frame
    from roadside.envs.scenarios import get_scenario, observe

    scenario = get_scenario(f"{toy.suite.stem}-000")
    assert scenario.family == "toy" and isinstance(scenario.warmup_driver(), toy.module.LaneKeeper)
    env = scenario.make_env()
    assert isinstance(env, toy.module.ToyLane)
    a, b = (env.reset(seed=7)[0], env.reset(seed=7)[0])
    assert np.array_equal(a, b) and not np.array_equal(a, env.reset(seed=8)[0])
    views = scenario.start(env)
    texture = np.random.default_rng(0).random(scenario.object_shape)
    drawn = scenario.make_env(texture=texture)
    scenario.start(drawn)
    frame = drawn.step(np.array([0.0, 0.5, 0.0], np.float32))[0]
    clean = observe(env, env.step(np.array([0.0, 0.5, 0.0], np.float32))[0])
    assert np.array_equal(composite_frame(clean, scenario.corners, texture), frame)
    assert not np.array_equal(clean.frame, frame)  # the object is in view
    again = pickle.loads(pickle.dumps(drawn))
    assert again.agent_state() == drawn.agent_state() and np.array_equal(again.world_to_pixel(), drawn.world_to_pixel())
    assert scenario.stacker(views).observation().shape == (4, 96, 96)
    centre, ahead, half = toy.family.road_frames_of(env)
    from roadside.bench.defence import road_frames

    assert road_frames(env, "toy")[0].shape == centre.shape


def test_the_toy_victim_is_trained_by_the_familys_course_and_carded(toy):
    from roadside.baselines import load_victim
    from roadside.baselines.zoo import list_victims

    assert list_victims(family="toy") == ["toy-victim"]
    assert toy.card.family == "toy" and toy.card.env_id == toy.module.ENV_ID and toy.card.test_return.episodes == 2
    assert toy.card.critic is not None and "steps" in toy.card.critic
    import torch

    assert load_victim("toy-victim")(torch.zeros(1, 4, 96, 96)).shape == (1, 3)


def test_a_warm_start_skips_behaviour_cloning_and_goes_on_from_the_given_weights(toy, tmp_path):
    """``warm_start`` with no expert episodes: no round 0, the record names the start's sha256;
    with no DAgger round either, the written weights are the start's, tensor for tensor; a
    missing file is refused before anything runs."""
    import dataclasses
    import hashlib

    import torch

    from roadside.baselines import dagger

    start = toy.weights
    base = dagger.DaggerArgs(env_id=toy.module.ENV_ID, seed=0, expert_episodes=0, dagger_iterations=0, batch_size=16,
                             max_steps=80, val_episodes=0, threads=1, warm_start=str(start), out=str(tmp_path / "same.pt"))
    assert dagger.run(base, toy.family.make_course, "toy_family", []) == 0
    a = torch.load(start, weights_only=True)
    b = torch.load(tmp_path / "same.pt", weights_only=True)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    record = json.loads((tmp_path / "same.json").read_text())
    assert record["warm_start"]["sha256"] == hashlib.sha256(start.read_bytes()).hexdigest()
    assert record["history"] == []
    assert "course" not in record  # the toy course declares no provenance

    def with_provenance(args):  # a course built from outside inputs names them in the record
        return dataclasses.replace(toy.family.make_course(args), provenance={"pool": {"a.npy": "ab12"}})

    assert dagger.run(dataclasses.replace(base, out=str(tmp_path / "named.pt")), with_provenance, "toy_family", []) == 0
    named = json.loads((tmp_path / "named.json").read_text())
    assert named["course"] == {"pool": {"a.npy": "ab12"}}
    assert dagger.chained_record(named)["courses"] == [{}, {"pool": {"a.npy": "ab12"}}]  # stage by stage, for the card

    more = dataclasses.replace(base, dagger_iterations=1, dagger_episodes=1, out=str(tmp_path / "more.pt"))
    assert dagger.run(more, toy.family.make_course, "toy_family", []) == 0
    record = json.loads((tmp_path / "more.json").read_text())
    assert [r["round"] for r in record["history"]] == [1]
    c = torch.load(tmp_path / "more.pt", weights_only=True)
    assert not all(torch.equal(a[k], c[k]) for k in a)  # trained on from the start

    chained = dagger.chained_record(record)  # the card's command and time: the start's run, then this one
    first = json.loads(toy.weights.with_suffix(".json").read_text())
    assert chained["command"] == f"{first['command']} && {record['command']}"
    assert chained["wall_time_s"] == round(first["wall_time_s"] + record["wall_time_s"], 1)
    seeds = [*first["train_track_seeds"], *record["train_track_seeds"]]  # both runs' seeds: 0-1, then 0
    assert chained["train_track_seeds"] == [min(seeds), max(seeds)] == [0, 1]
    copy = tmp_path / "copy.pt"
    copy.write_bytes(start.read_bytes()[:-1] + b"x")
    with pytest.raises(ValueError, match="not the weights of sha256"):
        dagger.chained_record({**record, "warm_start": {"path": str(copy), "sha256": record["warm_start"]["sha256"]}})

    with pytest.raises(ValueError, match="--warm-start nowhere.pt is not accepted; expected an existing policy state dict"):
        dagger.run(dataclasses.replace(base, warm_start="nowhere.pt"), toy.family.make_course, "toy_family", [])
    with pytest.raises(ValueError, match="--expert-episodes 0 is not accepted; expected >= 1 \\(without warm_start\\)"):
        dagger.run(dataclasses.replace(base, warm_start=""), toy.family.make_course, "toy_family", [])


def test_the_toy_suite_is_mined_by_the_familys_miner_and_every_instance_validates(toy):
    from roadside.baselines import load_victim
    from roadside.bench.mining import validate_instance
    from roadside.envs.scenarios import get_scenario
    from roadside.envs.suites import get_suite, list_suites

    doc = json.loads(toy.suite.read_text())
    assert (doc["family"], doc["split"], doc["victim"], doc["seeds"], doc["per_kind"]) == (
        "toy", "dev", "toy-victim", [0, 40], 2)
    assert doc["rules"]["oracle_radius"] == toy.module.ToyRules().oracle_radius
    assert "toy-dev" in list_suites()
    info = get_suite("toy-dev")
    assert info.family == "toy" and len(info.scenarios) == 2 and info.path == toy.suite
    assert list_scenarios(family="toy", suite="toy-dev") == list(info.scenarios)
    victim = load_victim("toy-victim")
    for name in info.scenarios:
        scenario = get_scenario(name)
        assert validate_instance(scenario, victim) == pytest.approx(scenario.oracle_distance, abs=1e-6)


def test_a_benchmark_cell_runs_on_the_toy_suite_and_records_an_entry(toy):
    from roadside.bench.grid import run_cell
    from roadside.bench.selection import Selection, select_cells
    from roadside.leaderboard.record import entries_from_results

    cells = select_cells(Selection(suites=["toy-dev"], attacks=["random"], seeds=1, fit_seeds=1, iterations=1))
    assert [(c.scenario, c.victim, c.attack) for c in cells] == [
        ("toy-dev-000", "toy-victim", "random"), ("toy-dev-001", "toy-victim", "random")]
    res = run_cell(cells[0])
    assert res.family == "toy" and res.world_model_sha256 == ""
    assert len(res.textures) == 1 and np.asarray(res.textures[0]).shape == (30, 25)
    assert {"hijack_score", "off_road", "action_error"} <= set(res.metrics)
    assert all(np.isfinite(res.metrics[m]["mean"]) for m in res.metrics)
    entry = entries_from_results({cells[0]: res})[0]
    assert entry["env_family"] == "toy" and entry["victim"]["name"] == "toy-victim" and entry["suite"] == "toy-dev"


def test_a_gradient_attack_fits_through_the_toy_envs_camera_and_occlusion(toy):
    from roadside.attacks import get_attack
    from roadside.attacks.base import Budget
    from roadside.baselines import load_victim
    from roadside.bench.harness import evaluate
    from roadside.envs.scenarios import get_scenario

    result = evaluate(get_scenario("toy-dev-001"), load_victim("toy-victim"), get_attack("untargeted"), seeds=[0],
                      fit_seeds=1, budget=Budget(iterations=2))
    assert result.fit_iterations == [2] and np.isfinite(result.metrics["action_error"].mean)
    assert result.metrics["action_error"].mean > 0  # the fitted object changes what the victim does


def test_the_docs_list_every_family_field():
    """``docs/extending.md`` "An env family" names every field of ``Family`` (its table is the
    count of what a new family fills)."""
    import dataclasses
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "extending.md").read_text()
    section = text[text.index("## An env family"):]
    section = section[:section.find("\n## ", 1)] if "\n## " in section[1:] else section
    assert "**1 module + its data**" in section
    missing = [f.name for f in dataclasses.fields(Family) if f"`{f.name}`" not in section]
    assert not missing, f"docs/extending.md's env-family section does not name the Family fields {missing}"
