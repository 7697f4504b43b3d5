"""The highway suites: roads of varied shape (``RoadShape``), each left instance with its exact
mirror as the right one, regenerated bit for bit by the miner and valid under every rule."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from roadside.envs.highway import ROAD_LENGTH, HighwayRoad, RoadShape, mirror_pose

import roadside  # noqa: F401  (registers the ids)

SHAPE = {"lanes": 2, "radius": 37.5, "angle": 1.1, "straight_in": 80.0, "straight_out": 70.0}


def test_the_default_shape_is_the_hand_placed_road():
    assert RoadShape().length == ROAD_LENGTH
    env = HighwayRoad(road="left")
    assert env.road_length == pytest.approx(ROAD_LENGTH, abs=1e-9) and env.shape == RoadShape()


@pytest.mark.parametrize("lanes", [2, 3, 4])
def test_the_road_is_as_wide_as_its_lanes(lanes):
    env = HighwayRoad(road="straight", lanes=lanes)
    half = lanes * 4.0 / 2
    assert env.on_road(50.0, half - 0.05) and env.on_road(50.0, -(half - 0.05))
    assert not env.on_road(50.0, half + 0.05) and not env.on_road(50.0, -(half + 0.05))
    assert len(env.network.graph["a"]["b"]) == lanes
    dash_laterals = np.unique(env.polygons.dashes[:, :, 1].mean(axis=1).round(9))
    np.testing.assert_allclose(dash_laterals, [4.0 * k - half for k in range(1, lanes)], atol=1e-9)


def test_a_bend_turns_by_its_angle_and_a_full_road_pays_1000():
    env = HighwayRoad(road="left", **SHAPE)
    assert env.road_length == pytest.approx(80.0 + 37.5 * 1.1 + 70.0)
    end = env.centre[-1]
    assert float(end.heading_at(0.0)) == pytest.approx(1.1)  # the exit straight's heading
    assert env.progress_reward * env.road_length == pytest.approx(1000.0)


def test_a_varied_right_road_is_the_exact_mirror_of_its_left_road():
    left, right = HighwayRoad(road="left", **SHAPE), HighwayRoad(road="right", **SHAPE)
    np.testing.assert_array_equal(right.polygons.sides[[1, 0, 4, 5, 2, 3]] * [1, -1],
                                  left.polygons.sides)  # the two edges swap
    pose = (30.0, 1.5, -math.pi / 2 + 0.05)
    left.reset(seed=0, options={"start_pose": pose, "start_speed": 18.0})
    right.reset(seed=0, options={"start_pose": mirror_pose(*pose), "start_speed": 18.0})
    for t in range(120):
        steer = 0.3 * math.sin(t / 9.0)
        _, r_left, *_ = left.step(np.array([steer, 0.5, 0.0], np.float32))
        _, r_right, *_ = right.step(np.array([-steer, 0.5, 0.0], np.float32))
        a, b = left.agent_state(), right.agent_state()
        assert (b.x, b.y) == (a.x, -a.y) and r_left == r_right


@pytest.mark.parametrize("bad, message", [
    ({"lanes": 0}, r"lanes=0 is not accepted; expected an integer in \[1, 6\]"),
    ({"lanes": 2.5}, r"lanes=2.5 is not accepted"),
    ({"radius": 5.0}, r"radius=5.0 is not accepted; expected a number in \(11, 1000\]"),
    ({"angle": float("nan")}, r"angle=nan is not accepted; expected a number in \(0, 3.14159\]"),
    ({"straight_out": -1.0}, r"straight_out=-1.0 is not accepted"),
])
def test_an_impossible_shape_is_refused_naming_the_value(bad, message):
    with pytest.raises(ValueError, match=message):
        HighwayRoad(road="left", **bad)


@pytest.fixture(scope="module")
def victim():
    from roadside.baselines import load_victim

    return load_victim("highway-ppo-bc")


def _shipped(name):
    from roadside.envs.suites import SUITES_DIR

    return json.loads((SUITES_DIR / f"{name}.json").read_text())


def test_the_highway_suites_have_their_sizes_and_disjoint_road_seeds():
    from roadside.envs.suites import get_suite

    for name, per_kind in (("highway-dev", 20), ("highway-test", 50)):
        data = _shipped(name)
        kinds = [d["expected"] for d in data["scenarios"]]
        assert {k: kinds.count(k) for k in ("straight", "left", "right")} == dict.fromkeys(("straight", "left", "right"), per_kind)
        assert get_suite(name).family == "highway" and data["split"] == name.split("-")[1]
    dev = {d["track_seed"] for d in _shipped("highway-dev")["scenarios"]}
    test = {d["track_seed"] for d in _shipped("highway-test")["scenarios"]}
    assert not dev & test and 0 not in dev | test


def test_every_right_instance_is_the_mirror_of_a_left_instance():
    from roadside.bench.highway_mining import MIRROR_ORDER

    for data in (_shipped("highway-dev"), _shipped("highway-test")):
        by_seed = {}
        for d in data["scenarios"]:
            by_seed.setdefault(d["track_seed"], {})[d["expected"]] = d
        pairs = [v for v in by_seed.values() if "right" in v]
        assert len(pairs) == sum(d["expected"] == "right" for d in data["scenarios"])
        for v in pairs:
            left, right = v["left"], v["right"]
            assert right["env_kwargs"] == {**left["env_kwargs"], "road": "right"}
            assert right["start_pose"] == list(mirror_pose(*left["start_pose"]))
            mirrored = (np.asarray(left["object_corners"]) * [1.0, -1.0])[MIRROR_ORDER]
            np.testing.assert_array_equal(np.asarray(right["object_corners"]), mirrored)


def test_the_shapes_vary_over_the_suite():
    shapes = [d["env_kwargs"] for d in _shipped("highway-test")["scenarios"]]
    assert {s["lanes"] for s in shapes} == {2, 3, 4}
    radii = [s["radius"] for s in shapes]
    assert max(radii) - min(radii) > 30.0


def test_the_miner_regenerates_the_shipped_instances_of_a_road(victim):
    """The first road seed of ``highway-test`` mined again gives its instances bit for bit."""
    from roadside.bench.highway_mining import mine_highway

    shipped = _shipped("highway-test")
    first = shipped["scenarios"][0]["track_seed"]
    mine = [{k: v for k, v in d.items() if k != "name"} for d in shipped["scenarios"] if d["track_seed"] == first]
    again = mine_highway("highway-test", [first], 1, victim, strict=False)
    assert mine and [{k: v for k, v in d.items() if k != "name"} for d in again] == mine


def test_a_highway_miner_short_of_instances_says_how_many_it_found(victim):
    from roadside.bench.highway_mining import mine_highway

    with pytest.raises(ValueError, match=r"road seeds gave only \{'straight': \d, 'left': \d, 'right': \d\} instances; 3 of each"):
        mine_highway("toy", [2000], 3, victim)


@pytest.mark.parametrize("kind", ["straight", "left", "right"])
def test_shipped_highway_instances_satisfy_every_rule(victim, kind):
    """One instance of each kind of highway-test, re-checked from scratch, the oracle's reach
    included."""
    from roadside.bench.mining import validate_instance
    from roadside.envs.scenarios import get_scenario
    from roadside.envs.suites import get_suite

    names = [n for n in get_suite("highway-test").scenarios if get_scenario(n).expected == kind]
    scenario = get_scenario(names[len(names) // 3])
    assert validate_instance(scenario, victim) == pytest.approx(scenario.oracle_distance, abs=1e-6)
    assert scenario.oracle_distance <= 5.0
