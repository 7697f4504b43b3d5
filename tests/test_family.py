"""Env families: the registry, and a new family added as one module plus its data — a toy
family registered from a temporary module, its scenario listed, validated and run as a
one-iteration ``random`` cell end to end, with a victim added as a zoo entry (no code)."""

from __future__ import annotations

import importlib
import json
import sys
import textwrap

import numpy as np
import pytest

from roadside.envs.family import Family, get_family, list_families, register_family, unregister_family
from roadside.envs.scenarios import list_scenarios

TOY_MODULE = '''
"""A toy env family: a HighwayRoad variant, a cruise-control driver, the registration."""
import gymnasium as gym
import numpy as np

from roadside.envs.family import Family, register_family
from roadside.envs.highway import HighwayRoad


class ToyRoad(HighwayRoad):
    """The straight highway road under another id (a new env of the family)."""


class CruiseDriver:
    """Straight ahead at ``target_speed`` [m/s]: gas below it, none above."""

    def __init__(self, target_speed: float):
        self.target_speed = float(target_speed)

    def act(self, env) -> np.ndarray:
        speed = float(np.hypot(*env.agent_state().velocity))
        return np.array([0.0, 0.5 if speed < self.target_speed else 0.0, 0.0], np.float32)


def road_quads(env):
    from roadside.envs.highway.geometry import road_quads as highway_road_quads

    return highway_road_quads(env)


if "toy/Road-v0" not in gym.registry:
    gym.register(id="toy/Road-v0", entry_point=f"{__name__}:ToyRoad", max_episode_steps=1000)
FAMILY = register_family(Family(
    name="toy", env_id="toy/Road-v0", warmup_driver=CruiseDriver, road_quads=road_quads,
    default_victim="toy-victim", world_model=None, scenario_files=(SCENARIO_FILE,),
))
'''


@pytest.fixture
def toy_family(tmp_path, monkeypatch):
    """The toy family's module and scenario file in a temporary folder, and a zoo holding one
    victim of the family (the highway victim's weights under a new card)."""
    from roadside.baselines.zoo import ZOO_DIR, get_entry
    from roadside.envs.scenarios import forget_files, get_scenario

    base = get_scenario("highway-straight")
    data = {"name": "toy-straight", "family": "toy", "env_id": "toy/Road-v0", "env_kwargs": {"road": "straight"},
            "track_seed": 0, "start_pose": list(base.start_pose), "warmup_steps": 60, "warmup_speed": 15.0,
            "window": 25, "max_window": 30, "object_corners": [list(c) for c in base.object_corners],
            "object_shape": list(base.object_shape), "target_pose": list(base.target_pose), "expected": "straight"}
    scenario_file = tmp_path / "toy_scenarios.json"
    scenario_file.write_text(json.dumps({"scenarios": [data]}))
    module = tmp_path / "toy_family_module.py"
    module.write_text(f"from pathlib import Path\nSCENARIO_FILE = Path({str(scenario_file)!r})\n"
                      + textwrap.dedent(TOY_MODULE))
    zoo = tmp_path / "zoo"
    zoo.mkdir()
    card = json.loads((ZOO_DIR / "index.json").read_text())["victims"]
    card = next(v for v in card if v["name"] == "highway-ppo-bc")
    (zoo / "toy-victim.pt").write_bytes((ZOO_DIR / card["file"]).read_bytes())
    (zoo / "index.json").write_text(json.dumps({"version": 1, "victims": [
        {**card, "name": "toy-victim", "family": "toy", "env_id": "toy/Road-v0", "file": "toy-victim.pt"}]}))
    monkeypatch.setenv("ROADSIDE_ZOO", str(zoo))
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("toy_family_module")
    assert get_entry("toy-victim").family == "toy"
    # The object where highway-straight has it relative to the car at the window's start.
    def car_at_start(scenario):
        env = scenario.make_env()
        scenario.start(env)
        return np.asarray(env.agent_state().position)

    shift = car_at_start(get_scenario("toy-straight")) - car_at_start(base)
    data["object_corners"] = (np.asarray(base.object_corners) + shift).tolist()
    data["target_pose"] = [base.target_pose[0] + shift[0], base.target_pose[1] + shift[1], base.target_pose[2]]
    scenario_file.write_text(json.dumps({"scenarios": [data]}))
    forget_files()
    yield mod
    unregister_family("toy")
    sys.modules.pop("toy_family_module", None)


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


def test_a_new_family_is_one_module_plus_data_and_runs_a_random_cell_end_to_end(toy_family):
    from roadside.bench.grid import run_cell
    from roadside.bench.selection import Selection, select_cells
    from roadside.envs.scenarios import get_scenario, list_scenarios
    from roadside.leaderboard.record import entries_from_results

    assert "toy" in list_families()
    assert list_scenarios(family="toy") == ["toy-straight"]
    scenario = get_scenario("toy-straight")
    scenario.validate()  # the toy driver's warm-up, the toy road surface: off the road, in view
    assert isinstance(scenario.warmup_driver(), toy_family.CruiseDriver)
    cells = select_cells(Selection(families=["toy"], attacks=["random"], seeds=1, fit_seeds=1, iterations=1))
    assert [(c.scenario, c.victim, c.attack) for c in cells] == [("toy-straight", "toy-victim", "random")]
    res = run_cell(cells[0])
    assert res.family == "toy" and res.world_model_sha256 == ""
    assert len(res.textures) == 1 and np.asarray(res.textures[0]).shape == (30, 25)
    assert all(np.isfinite(res.metrics[m]["mean"]) for m in res.metrics)
    assert len(res.clean_states[0]) == scenario.window + 1
    entry = entries_from_results({cells[0]: res})[0]
    assert entry["env_family"] == "toy" and entry["victim"]["name"] == "toy-victim"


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
