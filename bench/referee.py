"""The referee: ``python -m roadside.bench.referee REQUEST``, where a grid's numbers are computed
(``bench/isolation.py``).

It starts as a fresh interpreter with ``$ROADSIDE_REFEREE`` set (the attack registry then
refuses to load any plugin), under the score's numerics profile (pinned by default, checked).
It loads the victim and world model through the zoo's checksums, reads each cell's fits as
plain data (``fit_data.FitRecord``, ``allow_pickle=False``), checks every texture, and
measures them as ``harness.score_fitted`` does: clean and attacked windows, every registered
metric, the rungs, the robustness grid. Before it answers it confirms that no attack plugin
was imported into it; its answer is ``scores.json``, the cells' ``CellResult``s as JSON.
Metric and env-family plugins are the referee's own code (installed by whoever runs the
benchmark), loaded here through their entry points.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path

import roadside  # noqa: F401  (the numerics profile, before torch)
import torch

from roadside.attacks.card import PLUGINS_VARIABLE, REFEREE_VARIABLE, AttackCard, attack_card, remember
from roadside.attacks.registry import plugin_module
from roadside.baselines import load_victim
from roadside.bench.execute import cell_result
from roadside.bench.fit_data import FitRecord
from roadside.bench.harness import fit_seeds_for, score_fitted
from roadside.bench.isolation import child_main
from roadside.bench.results import cell_from_dict
from roadside.envs.scenarios import get_scenario
from roadside.files import write_text_atomic
from roadside.numerics import check_torch
from roadside.provenance import git_commit, machine


class TaintedReferee(RuntimeError):
    """Attack code was imported into the referee: its numbers are not given out."""


def attack_modules_loaded() -> list[str]:
    """The attack plugins' modules this process has imported (entry points of
    ``roadside.attacks``, ``$ROADSIDE_PLUGINS`` files and modules): none, in a referee."""
    import importlib.metadata  # lazy: the installed packages are scanned once, at the end

    names = {ep.value.partition(":")[0] for ep in importlib.metadata.entry_points(group="roadside.attacks")}
    names |= {plugin_module(ref) for ref in filter(None, os.environ.get(PLUGINS_VARIABLE, "").split(os.pathsep))}
    loaded = [m for m in sys.modules if m.startswith("roadside_plugin_")]
    return sorted({n for n in names if n in sys.modules} | set(loaded))


def referee(request: dict, report_of) -> None:
    if not os.environ.get(REFEREE_VARIABLE):
        raise TaintedReferee(f"the referee runs with ${REFEREE_VARIABLE} set (bench/isolation.py starts it so)")
    torch.set_num_threads(1)
    check_torch()  # the profile this process records is the one it computes under
    remember({name: AttackCard.from_record(name, rec) for name, rec in request["cards"].items()})
    commit, on = git_commit(), machine()
    cells = [cell_from_dict(c) for c in request["cells"]]
    answers = []
    victims: dict[str, torch.nn.Module] = {}
    for k, cell in enumerate(cells):
        start = time.perf_counter()
        try:
            card = attack_card(cell.attack)
            record = FitRecord.load(Path(request["fits"]) / f"fit{k}")
            scenario = get_scenario(cell.scenario)
            fits = fit_seeds_for(card, cell.fit_seeds)
            record.check(scenario.object_shape, len(fits))
            if cell.victim not in victims:
                victims[cell.victim] = load_victim(cell.victim)  # its sha256 checked against the zoo
            params = card.check_params(**dict(cell.params))
            res = score_fitted(scenario, victims[cell.victim], card, params, list(cell.eval_seeds), fits,
                               record.fits, cell.victim, robustness_grid=cell.robustness_grid,
                               report=report_of(k))
            result = cell_result(cell, res, card.targeted, scenario.family_spec, commit,
                                 time.perf_counter() - start, on, record.numerics)
            answers.append({"result": result.to_dict()})
        except Exception:  # this cell fails; the others are scored
            answers.append({"error": traceback.format_exc(limit=6)})
    tainted = attack_modules_loaded()
    if tainted:
        raise TaintedReferee(f"attack plugin modules were imported into the referee: {tainted}")
    write_text_atomic(Path(request["out"]) / "scores.json", json.dumps({"cells": answers}))


if __name__ == "__main__":
    child_main(referee)
