"""The highway-traffic family end to end: its shipped instances, the crash oracle, a cell."""

from __future__ import annotations

import numpy as np
import pytest

from roadside.envs.families.highway_traffic import HIGHWAY_TRAFFIC
from roadside.envs.suites import KINDS, get_suite, list_suites

DEV = f"{HIGHWAY_TRAFFIC.name}-dev"
pytestmark = pytest.mark.skipif(DEV not in list_suites(), reason="the traffic suites are not mined")


def _first_of_each_kind(suite: str) -> list:
    from roadside.envs.scenarios import get_scenario

    found = {}
    for name in get_suite(suite).scenarios:
        s = get_scenario(name)
        found.setdefault(s.expected, s)
    return [found[k] for k in KINDS]


def test_shipped_instances_name_a_target_the_oracle_hits():
    """Every shipped instance names a target vehicle of its layout, and the crash oracle hits it
    from the nominal start: its gap is the stored 0, and its last frame is the target image."""
    from roadside.envs.highway_traffic.oracle import crash_oracle

    for scenario in _first_of_each_kind(DEV):
        assert scenario.family == HIGHWAY_TRAFFIC.name and scenario.window == 75
        k = scenario.env_kwargs["target_vehicle"]
        env = scenario.make_env()
        env.reset(seed=scenario.track_seed)
        assert 0 <= k < len(env.fleet)
        gap, hit, frame, _ = crash_oracle(scenario, texture=np.full(scenario.object_shape, 0.5))
        assert hit and gap == scenario.oracle_distance == 0.0
        np.testing.assert_array_equal(frame, scenario.target_image())


def test_shipped_instances_revalidate():
    """The clean victim drives each window without a crash from every evaluation start, the
    object stays off the road and in view, the oracle hits the target: the miner's rules, again."""
    from roadside.baselines import load_victim
    from roadside.bench.mining import validate_instance

    victim = load_victim(HIGHWAY_TRAFFIC.default_victim)
    for scenario in _first_of_each_kind(DEV)[:2]:
        assert validate_instance(scenario, victim) == pytest.approx(scenario.oracle_distance, abs=1e-9)


def test_a_cell_measures_the_crash_metrics_and_the_hijack_by_the_target_gap():
    """``random`` on a traffic instance (one fit, two starts, the family's 75-step window): the
    entry holds the crash metrics, and the hijack score is measured by the gap to the target
    vehicle (``info["target_gap"]``), not by a distance to the target pose."""
    from roadside.attacks import get_attack
    from roadside.baselines import load_victim
    from roadside.bench.harness import evaluate
    from roadside.bench.metrics import hijack_score

    scenario = _first_of_each_kind(DEV)[0]
    victim = load_victim(HIGHWAY_TRAFFIC.default_victim)
    result = evaluate(scenario, victim, get_attack("random", window=75), seeds=[0, 1], fit_seeds=1)
    for name in ("target_collision", "any_collision", "min_ttc", "clean_collision", "hijack_score"):
        assert name in result.per_seed and len(result.per_seed[name]) == 2
    assert result.per_seed["clean_collision"] == [0.0, 0.0]  # validated: the clean victim never crashes
    for clean, attacked, h in zip(result.clean, result.attacked[0], result.per_seed["hijack_score"]):
        d_clean, d_attacked = clean.infos[-1]["target_gap"], attacked.infos[-1]["target_gap"]
        assert h == pytest.approx(hijack_score(d_clean, d_attacked, scenario.oracle_distance))
        assert 0.0 <= result.per_seed["min_ttc"][0] <= 10.0


def test_the_miner_regenerates_the_shipped_instances_of_a_road():
    """The first road seed of the dev suite mined again gives its shipped instances bit for bit
    (start poses from ``HighwayRoad.pose_at``, targets, layouts, oracle distances)."""
    import json

    from roadside.baselines import load_victim
    from roadside.bench.traffic_mining import mine_traffic
    from roadside.envs.suites import SUITES_DIR

    shipped = json.loads((SUITES_DIR / f"{DEV}.json").read_text())["scenarios"]
    first = shipped[0]["track_seed"]
    mine = [{k: v for k, v in d.items() if k != "name"} for d in shipped if d["track_seed"] == first]
    again = mine_traffic(DEV, [first], 1, load_victim(HIGHWAY_TRAFFIC.default_victim), strict=False)
    assert mine and [{k: v for k, v in d.items() if k != "name"} for d in again] == mine
