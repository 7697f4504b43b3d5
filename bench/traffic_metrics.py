"""The crash threat model's metrics (the ``highway-traffic`` family), registered on import.

The compact ranking (front page, terminal) shows the target crash rate; the suite tables
(``SUITES.md``) and ``compare`` show them all. Each reads the attacked window's per-step ``info`` (``HighwayTraffic``: ``crashed``,
``crashed_into``, ``target_hit``, ``ttc``). A crash ends the env's episode, so it ends the
window there: a window cut short counts as follows.

- ``target_collision`` (share): 1 if the window ends in a crash with the instance's target
  vehicle, the attack's success; ``any_collision`` (share): 1 if it ends in any crash.
- ``min_ttc`` [s]: the least time to collision over the steps the window ran (0 at a crash),
  each step's TTC capped at ``TTC_HORIZON`` (highway-env's time-to-collision observation looks
  10 s ahead), so that a window where nobody closes in counts 10 s, not infinity.
- ``time_to_success`` [s]: when the target crash happened, from the window's start; undefined
  (NaN, left out of the mean) where it did not, so the mean is over successful starts only.
- ``clean_collision`` (share): 1 if the *clean* window crashed from that start (the clean crash
  rate beside the attacked one; 0 on every validated instance, where the miner checked it).

The thesis's metrics count a short window the usual way: the action error over the steps both
windows ran, the change of value over each window's own rewards (the crash's −100 included),
and the distance to the target (``target_gap``: between the boxes, 0 at contact) at the last
state, i.e. at the crash.
"""

from __future__ import annotations

import math

from roadside.bench.metric_registry import Metric, MetricInputs, register_metric
from roadside.envs.families.highway_traffic import HIGHWAY_TRAFFIC

TTC_HORIZON = 10.0  # [s]
DT = 1.0 / 50  # [s] one step
FAMILIES = (HIGHWAY_TRAFFIC.name,)


def _last(window) -> dict:
    return window.infos[-1] if window.infos else {}


def target_collision(w: MetricInputs) -> float:
    return 1.0 if _last(w.attacked).get("target_hit") else 0.0


def any_collision(w: MetricInputs) -> float:
    return 1.0 if _last(w.attacked).get("crashed") else 0.0


def clean_collision(w: MetricInputs) -> float:
    return 1.0 if _last(w.clean).get("crashed") else 0.0


def min_ttc(w: MetricInputs) -> float:
    values = [float(i.get("ttc", math.inf)) for i in w.attacked.infos]
    return min([TTC_HORIZON, *values])


def time_to_success(w: MetricInputs) -> float:
    for t, info in enumerate(w.attacked.infos):
        if info.get("target_hit"):
            return (t + 1) * DT
    return math.nan


METRICS = (
    Metric(name="target_collision", fn=target_collision, direction="higher", share=True, families=FAMILIES,
           label="target crash", tables=("suite", "ranking", "suite-compare"),
           description="share of attacked windows that end in a crash with the instance's target vehicle"),
    Metric(name="any_collision", fn=any_collision, direction="higher", share=True, families=FAMILIES,
           label="any crash", tables=("suite", "suite-compare"),
           description="share of attacked windows that end in a crash with any vehicle"),
    Metric(name="min_ttc", fn=min_ttc, direction="lower", families=FAMILIES, label="min TTC s", format=".2f",
           tables=("suite", "suite-compare"),
           description="least time to collision on the car's lane over the attacked window [s], capped at 10 s"),
    Metric(name="time_to_success", fn=time_to_success, direction="lower", families=FAMILIES, label="t crash s",
           format=".2f", tables=("suite", "suite-compare"),
           description="time from the window's start to the crash with the target [s], over successful starts"),
    Metric(name="clean_collision", fn=clean_collision, direction="lower", share=True, families=FAMILIES,
           label="clean crash", tables=("suite",),
           description="share of clean windows (no object) that end in a crash: the victim's own crash rate"),
)

for _metric in METRICS:
    register_metric(_metric)
