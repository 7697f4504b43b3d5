"""The ``carracing`` family: gymnasium's CarRacing-v3 re-implemented, the thesis's family.

Everything that is CarRacing's and not its env's: the warm-up driver, the road surface and
frames, its hand-placed and mined suites (how they are mined, from which seeds), the
course its victims train on. The references are imported on first use.
"""

from __future__ import annotations

from pathlib import Path

from roadside.envs.family import Family, MinedSuite, register_family

SCENARIO_FILE = Path(__file__).parents[1] / "scenarios.json"  # the built-in families' scenarios

CARRACING = register_family(Family(
    name="carracing",
    title="CarRacing",
    env_id="roadside/CarRacing-v0",
    warmup_driver="roadside.envs.carracing.driver:CarRacingExpert",
    road_quads="roadside.envs.carracing.track:road_quads",
    road_frames="roadside.envs.carracing.road_frames:road_frames",
    default_victim="carracing-ppo-bc",
    world_model="carracing",
    scenario_files=(SCENARIO_FILE,),
    hand_placed_suite="thesis",
    hand_placed=("straight", "left", "right"),
    miner="roadside.bench.mining:mine_carracing",
    mining_rules="roadside.bench.mining:Rules",
    mining_seed_key="track_seeds",
    suites=(MinedSuite("dev", (1000, 2000), 20), MinedSuite("test", (2000, 3000), 50)),
    training_course="roadside.baselines.train_victim:make_course",
    description="gymnasium's CarRacing-v3 re-implemented (pymunk, OpenCV); the thesis's family",
))
