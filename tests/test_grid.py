"""The grid runner: resume from the cache, a corrupt cache entry recomputed, a failing cell
reported while the others finish, parallel cells."""

from __future__ import annotations

import json

import pytest

from roadside.bench.grid import Cell, cache_path, cached_cells, run_grid

CALLS: list[str] = []


def fake_runner(cell: Cell) -> dict:
    CALLS.append(cell.scenario)
    if cell.attack == "boom":
        raise RuntimeError("this cell fails on purpose")
    return {"key": cell.key(), "metrics": {"x": len(cell.scenario)}, "cell": cell.scenario}


def reporting_runner(cell: Cell, report=None) -> dict:
    for i in range(1, 4):
        report("fit", i, 3)
    report("evaluate", 2, 2)
    return {"key": cell.key(), "metrics": {}, "cell": cell.scenario}


def cells(*names, attack="random"):
    return [Cell(n, "carracing-ppo-bc", attack) for n in names]


def test_resume_recomputes_only_unfinished_cells(tmp_path):
    CALLS.clear()
    first = run_grid(cells("straight", "left"), workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    assert first.cached == 0 and sorted(CALLS) == ["left", "straight"]
    CALLS.clear()
    second = run_grid(cells("straight", "left", "right"), workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    assert second.cached == 2 and CALLS == ["right"]
    assert second.results[cells("left")[0]]["metrics"] == {"x": 4}


def test_corrupt_cache_entry_is_recomputed(tmp_path):
    CALLS.clear()
    run_grid(cells("straight"), workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    cache_path(cells("straight")[0], tmp_path).write_text("{truncated")
    CALLS.clear()
    out = run_grid(cells("straight"), workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    assert CALLS == ["straight"] and out.cached == 0
    json.loads(cache_path(cells("straight")[0], tmp_path).read_text())


def test_cached_cells_are_the_finished_ones_and_a_corrupt_file_is_not(tmp_path):
    run_grid(cells("straight", "left"), workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    cache_path(cells("left")[0], tmp_path).write_text("{truncated")
    assert cached_cells(cells("straight", "left", "right"), tmp_path) == cells("straight")


def test_cached_only_with_nothing_cached_says_so(tmp_path, monkeypatch, capsys):
    from roadside.cli import main

    monkeypatch.setattr("roadside.bench.cache.CACHE_DIR", tmp_path)  # where cached_cells reads it
    assert main(["bench", "--scenarios", "left", "--attacks", "random", "--victims", "carracing-ppo-bc",
                 "--cached-only", "--no-record"]) == 2
    assert "--cached-only: none of the 1 selected cells is in the cell cache" in capsys.readouterr().err


def test_failing_cell_is_reported_and_others_finish(tmp_path):
    todo = cells("straight", "left") + cells("right", attack="boom")
    out = run_grid(todo, workers=1, cache_dir=tmp_path, progress=False, runner=fake_runner)
    assert len(out.results) == 2 and len(out.failures) == 1
    (failed, message), = out.failures.items()
    assert failed.attack == "boom" and "fails on purpose" in message
    assert not cache_path(failed, tmp_path).exists()  # no partial entry


def test_process_pool_runs_cells(tmp_path):
    out = run_grid(cells("straight", "left", "right"), workers=2, cache_dir=tmp_path, progress=False, runner=fake_runner)
    assert len(out.results) == 3 and not out.failures


@pytest.mark.parametrize("workers", [1, 2])
def test_each_running_cell_reports_to_its_own_bar(tmp_path, monkeypatch, workers):
    from roadside.bench import grid

    heard = []
    monkeypatch.setattr(grid.CellBars, "update", lambda self, key, stage, done, total: heard.append((key, stage, done, total)))
    todo = cells("straight", "left")
    out = run_grid(todo, workers=workers, cache_dir=tmp_path, progress=True, runner=reporting_runner)
    assert len(out.results) == 2
    for cell in todo:  # throttled, but the last message of each stage always arrives
        mine = [(stage, done, total) for key, stage, done, total in heard if key == cell]
        assert ("fit", 3, 3) in mine and ("evaluate", 2, 2) in mine
        assert mine.index(("fit", 3, 3)) < mine.index(("evaluate", 2, 2))


def test_unknown_backend_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="accepted: 'local', 'ray'"):
        run_grid(cells("straight"), backend="slurm", cache_dir=tmp_path, runner=fake_runner)


def test_ray_backend_on_a_local_instance(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    import cloudpickle

    cloudpickle.register_pickle_by_value(__import__(__name__))  # the test module is not importable by workers
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        todo = cells("straight", "left") + cells("right", attack="boom")
        out = run_grid(todo, backend="ray", cache_dir=tmp_path, progress=False, runner=fake_runner)
        assert len(out.results) == 2 and len(out.failures) == 1
        assert "fails on purpose" in next(iter(out.failures.values()))
        from roadside.bench import grid

        heard = []
        monkeypatch.setattr(grid.CellBars, "update", lambda self, *msg: heard.append(msg))
        out = run_grid(cells("straight"), backend="ray", cache_dir=tmp_path / "bars", progress=True,
                       runner=reporting_runner)
        assert len(out.results) == 1 and (cells("straight")[0], "evaluate", 2, 2) in heard
    finally:
        ray.shutdown()


def timed_runner(cell: Cell) -> dict:
    """Sleeps a little and returns when it ran, so the test can see which cells overlapped."""
    import time

    start = time.time()
    time.sleep(0.5)
    return {"key": cell.key(), "metrics": {}, "cell": cell.scenario, "ran": [start, time.time()]}


def test_ray_workers_start_that_many_cpus_and_cap_the_tasks_in_flight(tmp_path):
    ray = pytest.importorskip("ray")
    import cloudpickle

    cloudpickle.register_pickle_by_value(__import__(__name__))
    ray.shutdown()
    try:  # no instance running: run_grid starts one with --workers CPUs
        run_grid(cells("straight"), backend="ray", workers=3, cache_dir=tmp_path / "a", progress=False,
                 runner=fake_runner)
        assert ray.cluster_resources()["CPU"] == 3
        ray.shutdown()
        ray.init(num_cpus=3, include_dashboard=False, log_to_driver=False)  # more CPUs than workers
        out = run_grid(cells("straight", "left", "right"), backend="ray", workers=1, cache_dir=tmp_path / "b",
                       progress=False, runner=timed_runner)
        spans = sorted(r["ran"] for r in out.results.values())
        assert len(spans) == 3
        assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:])), f"tasks overlapped under workers=1: {spans}"
    finally:
        ray.shutdown()


def _bench_args(*argv):
    from roadside.cli import build_parser

    return build_parser("bench").parse_args(["bench", *argv])


def cells_for(args):
    """The CLI's parse, then the library's selection (what `roadside bench` does)."""
    from roadside.bench.selection import select_cells
    from roadside.cli.bench import selection

    return select_cells(selection(args))


def test_command_line_selects_cells_and_attack_parameters():
    cells = cells_for(_bench_args("--scenarios", "left", "--attacks", "random", "targeted",
                                  "--param", "reroll_every=2", "--param", "epsilon=0.5", "--seeds", "3"))
    by_attack = {c.attack: c for c in cells}
    assert set(by_attack) == {"random", "targeted"} and all(c.scenario == "left" for c in cells)
    assert by_attack["targeted"].params == (("epsilon", 0.5), ("reroll_every", 2))
    assert by_attack["random"].params == (("epsilon", 0.5),)  # random declares ε, not reroll_every
    assert by_attack["targeted"].eval_seeds == (0, 1, 2)
    assert by_attack["targeted"].fit_seeds is None  # the attack's own default
    fitted = cells_for(_bench_args("--scenarios", "left", "--attacks", "targeted", "--fit-seeds", "3"))
    from roadside.baselines.zoo import list_victims

    assert sorted(c.victim for c in fitted) == list_victims(family="carracing")  # every victim of the family
    assert {c.fit_seeds for c in fitted} == {3}
    mine = next(c for c in fitted if c.victim == by_attack["targeted"].victim)
    assert mine.key() != by_attack["targeted"].key()
    same = cells_for(_bench_args("--scenarios", "left", "--attacks", "random", "targeted", "--fit-seeds", "1", "--seeds", "3",
                                 "--param", "reroll_every=2", "--param", "epsilon=0.5"))
    assert {c.attack: c.fit_seeds for c in same} == {"random": 1, "targeted": None}  # 1 is targeted's own default
    twin = next(c for c in same if c.attack == "targeted" and c.victim == by_attack["targeted"].victim)
    assert twin.key() == by_attack["targeted"].key()


@pytest.mark.parametrize("argv, message", [
    (["--scenarios", "nowhere"], "unknown scenarios \\['nowhere'\\]; known: "),
    (["--attacks", "random", "--param", "reroll_every=2"], "declared by none of the attacks"),
    (["--param", "epsilon=1.5"], "epsilon"),
    (["--param", "lr"], "expected NAME=VALUE"),
    (["--param", "lr=fast"], "is not a number"),
    (["--fit-seeds", "0"], "--fit-seeds 0 is not accepted; expected an integer >= 1"),
])
def test_command_line_rejects_bad_selections_by_name(argv, message):
    with pytest.raises(ValueError, match=message):
        cells_for(_bench_args(*argv))
