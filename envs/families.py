"""The built-in env families, registered on ``import roadside`` (which imports this module).

Each is one ``register_family`` call; the references are ``"module:attribute"`` strings,
imported on first use, so that registering costs nothing and ``roadside.envs`` never
imports the drivers in ``roadside.baselines``. A new family is one module like this entry
(env + driver + registration) plus its scenario file: see ``docs/extending.md``.
"""

from __future__ import annotations

from pathlib import Path

from roadside.envs.family import Family, VictimTest, register_family

SCENARIO_FILE = Path(__file__).with_name("scenarios.json")  # the built-in families' scenarios

CARRACING = register_family(Family(
    name="carracing",
    env_id="roadside/CarRacing-v0",
    warmup_driver="roadside.baselines.expert:CarRacingExpert",
    road_quads="roadside.envs.carracing.track:road_quads",
    default_victim="carracing-ppo-bc",
    world_model="carracing",
    scenario_files=(SCENARIO_FILE,),
    description="gymnasium's CarRacing-v3 re-implemented (pymunk, OpenCV); the thesis's family",
))

HIGHWAY = register_family(Family(
    name="highway",
    env_id="roadside/HighwayRoad-v0",
    warmup_driver="roadside.baselines.highway_expert:HighwayExpert",
    road_quads="roadside.envs.highway.geometry:road_quads",
    default_victim="highway-ppo-bc",
    world_model="highway",
    scenario_files=(SCENARIO_FILE,),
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
    mining_rules="roadside.bench.highway_mining:HighwayRules",
    description="highway-env roads (straight, left, right mirrored) with CarRacing-style observations",
))
