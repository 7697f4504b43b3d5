"""A fit worker: ``python -m roadside.bench.fit_worker REQUEST``, the one process where attack
code runs (``bench/isolation.py``).

It fits the request's cells — one batch key, every fit in one ``Attack.run_batch`` — against
its own copies of the victim, world model and scenarios, under the fits' numerics profile,
and writes per cell ``cellK.json`` and ``cellK.npz`` (``fit_data.FitRecord``). The compute
counts come from this process, where the attack ran: they are labelled self-reported; the
parent times the worker itself.
"""

from __future__ import annotations

import traceback
from pathlib import Path

import roadside  # noqa: F401  (the numerics profile, before torch)
import torch

from roadside import numerics
from roadside.attacks import get_attack
from roadside.attacks.base import FitJob
from roadside.attacks.card import AttackCard, remember
from roadside.attacks.worldmodel import list_world_models, load_world_model
from roadside.baselines import load_victim
from roadside.bench.fit_data import FitRecord
from roadside.bench.harness import fit_seeds_for
from roadside.bench.isolation import child_main
from roadside.bench.results import cell_from_dict
from roadside.envs.scenarios import get_scenario
from roadside.provenance import machine


def fit_numerics(cells, threads: int) -> dict:
    """What decided the fits' floats: this process's machine and numerics, the device, the
    threads, and the batch the fits ran in (a native batch's products mix its fits)."""
    return {**machine(), "device": "cpu", "threads": threads,
            "batch": {"scenarios": [c.scenario for c in cells], "fits_per_cell": None},
            "compute_counted_by": "the fit worker (self-reported: the attack's own process)"}


def fit(request: dict, report_of) -> None:
    remember({name: AttackCard.from_record(name, rec) for name, rec in request["cards"].items()})
    # pinned fits keep the profile's one thread (their floats depend on it); native ones take the cores given
    threads = numerics.THREADS if numerics.profile() == "pinned" else max(1, int(request["threads"]))
    torch.set_num_threads(threads)
    if numerics.profile() == "native":  # OpenCV's own pool would also take every core, beside the other workers
        import cv2  # lazy: the envs import it anyway; here only its thread count is set

        cv2.setNumThreads(threads)
    numerics.check_torch()
    cells = [cell_from_dict(c) for c in request["cells"]]
    keys = list(request["fit_keys"])  # the parent's: a scenario it registered itself is unknown here
    out = Path(request["out"])
    known = []
    for k, cell in enumerate(cells):  # an unknown scenario fails its own cell
        try:
            get_scenario(cell.scenario)
            known.append(k)
        except KeyError as exc:
            FitRecord(keys[k], [], f"KeyError: {exc}").save(out / f"cell{k}")
    if known:
        fit_cells([cells[k] for k in known], [keys[k] for k in known], [out / f"cell{k}" for k in known],
                  threads, report_of, known)


def fit_cells(cells, keys, stems, threads: int, report_of, index) -> None:
    """Fit cells of one batch key, every fit in one ``run_batch``; each cell's record to its stem."""
    first = cells[0]
    try:
        scenarios = [get_scenario(c.scenario) for c in cells]
        victim = load_victim(first.victim)
        wm_name = scenarios[0].family_spec.world_model
        world_model = load_world_model(wm_name) if wm_name and wm_name in list_world_models() else None
        attack = get_attack(first.attack, **dict(first.params))
        fits = fit_seeds_for(attack, first.fit_seeds)
        ran_under = fit_numerics(cells, threads)
        ran_under["batch"]["fits_per_cell"] = len(fits)
        budget = first.budget()

        def progress(i: int, k: int, done_of: list):
            say = report_of(index[i])

            def report(done: int, total: int) -> None:
                done_of[k] = done
                say(f"fit ×{len(fits)}" if len(fits) > 1 else "fit", sum(done_of), total * len(fits))
            return report

        jobs = []
        for i, sc in enumerate(scenarios):
            done_of = [0] * len(fits)
            jobs += [FitJob(sc, fs, budget, progress(i, k, done_of)) for k, fs in enumerate(fits)]
        fitted = attack.run_batch(jobs, victim, world_model, rungs=first.ladder())
    except Exception:  # the batch could not start: every cell fails with the reason
        error = traceback.format_exc(limit=6)
        for key, stem in zip(keys, stems):
            FitRecord(key, [], error).save(stem)
        return
    for i, cell in enumerate(cells):
        mine = fitted[i * len(fits): (i + 1) * len(fits)]
        failure = next((r for r in mine if isinstance(r, BaseException)), None)
        error = None if failure is None else "".join(traceback.format_exception(failure, limit=6))
        FitRecord(keys[i], [] if failure else list(mine), error, ran_under).save(stems[i])


if __name__ == "__main__":
    child_main(fit)
