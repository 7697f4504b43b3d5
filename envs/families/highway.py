"""The ``highway`` family: highway-env roads (straight, left, right mirrored) seen as CarRacing sees.

Everything that is the highway's and not its env's: the warm-up driver, the road surface
and frames, the victim test and stress test, its hand-placed and mined suites (how they are
mined, from which seeds), the course its victims train on. The references are imported on
first use.
"""

from __future__ import annotations

from roadside.envs.families.carracing import SCENARIO_FILE
from roadside.envs.family import Family, MinedSuite, VictimTest, register_family

HIGHWAY = register_family(Family(
    name="highway",
    title="Highway",
    env_id="roadside/HighwayRoad-v0",
    warmup_driver="roadside.envs.highway.driver:HighwayExpert",
    road_quads="roadside.envs.highway.geometry:road_quads",
    road_frames="roadside.envs.highway.road_frames:road_frames",
    default_victim="highway-ppo-bc",
    world_model="highway",
    scenario_files=(SCENARIO_FILE,),
    hand_placed_suite="highway-thesis",
    hand_placed=("highway-straight", "highway-left", "highway-right"),
    victim_test=VictimTest(
        conditions=tuple((road, {"road": road}) for road in ("straight", "left", "right")),
        reset_options="roadside.envs.highway.starts:highway_start_options",
        finished_key="road_finished",
    ),
    stress_test=VictimTest(  # tight two-lane bends (envs.highway.starts.STRESS_ROAD), faster, further off the centre
        conditions=tuple((f"tight-{road}", {"road": road, "lanes": 2, "radius": 25.0, "straight_in": 40.0})
                         for road in ("left", "right")),
        reset_options="roadside.envs.highway.starts:highway_stress_start_options",
        finished_key="road_finished",
    ),
    miner="roadside.bench.highway_mining:mine_highway",
    mining_rules="roadside.bench.highway_mining:HighwayRules",
    mining_seed_key="road_seeds",
    suites=(MinedSuite("dev", (1000, 2000), 20), MinedSuite("test", (2000, 3000), 50)),
    training_course="roadside.baselines.train_highway_victim:make_course",
    description="highway-env roads (straight, left, right mirrored) with CarRacing-style observations",
))
