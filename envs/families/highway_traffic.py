"""The ``highway-traffic`` family: the highway roads with highway-env's IDM traffic around the car.

Everything that is the traffic family's and not its env's: the warm-up driver (lane and
distance kept), the road surface and frames (the highway's), the victim test (no crash, from
the traffic starts), its mined suites (a target vehicle each: the crash threat model) and how
they are mined, the course its victims train on. The references are imported on first use.
"""

from __future__ import annotations

from roadside.envs.family import Family, MinedSuite, VictimTest, register_family

ROADS = ("straight", "left", "right")
TEST_DENSITY = 3.0  # [vehicles / 100 m / lane]: the victim test's traffic, between the training's 2 and 4

HIGHWAY_TRAFFIC = register_family(Family(
    name="highway-traffic",
    title="Highway with traffic",
    env_id="roadside/HighwayTraffic-v0",
    entry_point="roadside.envs.highway_traffic:HighwayTraffic",
    warmup_driver="roadside.envs.highway_traffic.driver:TrafficExpert",
    road_quads="roadside.envs.highway.geometry:road_quads",
    road_frames="roadside.envs.highway.road_frames:road_frames",
    default_victim="traffic-bc",
    world_model="highway-traffic",
    victim_test=VictimTest(
        conditions=tuple((road, {"road": road, "density": TEST_DENSITY}) for road in ROADS),
        reset_options="roadside.envs.highway_traffic.starts:traffic_start_options",
        finished_key="road_finished",
        rate_keys=("crashed",),
    ),
    miner="roadside.bench.traffic_mining:mine_traffic",
    mining_rules="roadside.bench.traffic_mining:TrafficRules",
    mining_seed_key="road_seeds",
    suites=(MinedSuite("dev", (1000, 2000), 20), MinedSuite("test", (2000, 3000), 50)),
    training_course="roadside.baselines.train_traffic_victim:make_course",
    metrics="roadside.bench.traffic_metrics",
    target_image="roadside.envs.highway_traffic.oracle:target_frame",
    target_distance="roadside.envs.highway_traffic.oracle:target_distance",
    description="the highway roads with IDM traffic ahead, behind and beside the car; crash threat model",
))
