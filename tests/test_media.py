"""The entries' videos: which ones each entry has (from its numbers alone), drawn into the
untracked ``media/`` folder from the entries' stored textures."""

from __future__ import annotations

import copy
import json
import math

import av
import numpy as np
import pytest

from roadside.leaderboard.media import Video, best_and_worst, draw_videos, planned_videos


def recorded_entry(entries, scenario: str = "left", victim: str = "carracing-ppo-bc") -> dict:
    """A real entry (``record``) on ``scenario`` with one stored texture, from a made-up result
    (its numbers do not matter to the videos, so no fit runs)."""
    from roadside.bench.grid import Cell
    from roadside.bench.results import CellResult
    from roadside.leaderboard.record import record

    cell = Cell(scenario, victim, "targeted", (("epsilon", 0.9),), (0, 1), 1, 10)
    est = {"mean": 5.0, "low": 5.0, "high": 5.0, "n": 2}
    names = ("action_error", "change_of_value", "target_distance", "image_distance")
    texture = np.random.default_rng(0).random((30, 25)).astype(np.float32)
    states = [[[0.0] * 6] * 3] * 2
    res = CellResult(
        cell=cell, key=cell.key(), family="carracing", victim_sha256="ab" * 32, world_model_sha256="",
        params={"epsilon": 0.9}, targeted=True, metrics={m: est for m in names}, per_seed={m: [5.0, 5.0] for m in names},
        clean={"target_distance": est, "image_distance": est}, fit_seeds=[0], eval_seeds=[0, 1], fit_seconds=[1.0],
        eval_seconds=1.0, wall_seconds=1.0, git_commit="", textures=[texture.tolist()], clean_states=states,
        attacked_states=[states], robustness=None)
    [path] = record({cell: res}, entries)
    return json.loads(path.read_text())


def suite_entry(scores: dict[str, list[float]]) -> dict:
    return {"id": "s", "suite": "carracing-test",
            "scenarios": {name: {"per_seed": {"hijack_score": values}} for name, values in scores.items()}}


def test_a_hand_placed_entry_has_one_video_per_scenario():
    entry = {"id": "e", "scenarios": {"right": {}, "left": {}, "straight": {}}}
    assert planned_videos(entry) == [Video("e", sc, f"{sc} video", f"{sc}-attack.mp4") for sc in ("left", "right", "straight")]
    assert planned_videos(entry)[0].href == "media/e/left-attack.mp4"


def test_a_suite_entry_has_its_best_and_worst_instances():
    scores = {f"carracing-test-{k:03d}": [k / 10, k / 10 + 0.1] for k in range(12)}
    scores["carracing-test-012"] = [math.nan, math.nan]  # no finite score: never chosen
    scores["carracing-test-013"] = [math.nan, 2.0]  # NaN left out of the mean
    videos = planned_videos(suite_entry(scores))
    assert [v.name for v in videos] == (
        ["best-carracing-test-013-attack.mp4"] + [f"best-carracing-test-{k:03d}-attack.mp4" for k in (11, 10, 9, 8)]
        + [f"worst-carracing-test-{k:03d}-attack.mp4" for k in range(5)])
    assert videos[0].label == "best carracing-test-013 video"
    assert videos[-1].href == "media/s/worst-carracing-test-004-attack.mp4"
    best, worst = best_and_worst({n: {"hijack_score": v} for n, v in scores.items()}, show=1)
    assert best == [("carracing-test-013", 2.0)] and worst == [("carracing-test-000", pytest.approx(0.05))]


def test_draw_videos_writes_the_missing_ones_from_the_stored_texture(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ROADSIDE_LEADERBOARD", str(tmp_path))
    entry = recorded_entry(tmp_path / "entries")
    stale = tmp_path / "media" / entry["id"] / "best-gone-attack.mp4"  # no longer planned
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"an earlier plan")
    [path] = draw_videos([entry], progress=False)
    assert path == tmp_path / "media" / entry["id"] / "left-attack.mp4" and not stale.exists()
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(frames) == 26 and frames[0].shape == (288, 576, 3)  # the window's 25 steps and the start; clean | attacked
    first = path.read_bytes()
    assert draw_videos([entry], progress=False) == []  # already there
    assert draw_videos([entry], only_missing=False, progress=False) == [path]
    assert path.read_bytes() == first  # drawn again: the same bytes

    bare = copy.deepcopy(entry)
    del bare["scenarios"]["left"]["textures"]
    bare["id"] = "bare"
    assert draw_videos([bare], progress=False) == []
    assert "bare: no stored texture for left; its videos are not drawn" in capsys.readouterr().err
    assert not (tmp_path / "media" / "bare").exists()


def test_build_media_on_a_fresh_leaderboard_draws_the_videos_its_pages_name(tmp_path, monkeypatch, capsys):
    """``roadside leaderboard build --media`` (the option after the action): the videos the
    entry page names exist afterwards, as H.264, and a second build draws nothing."""
    from roadside.cli import main

    monkeypatch.delenv("ROADSIDE_LEADERBOARD", raising=False)
    entry = recorded_entry(tmp_path / "entries")
    assert main(["leaderboard", "build", "--media", "--leaderboard", str(tmp_path)]) == 0
    assert "1 videos drawn" in capsys.readouterr().out
    page = (tmp_path / "site" / f"{entry['id']}.html").read_text()
    named = [v.href for v in planned_videos(entry)]
    assert named and all(f'src="../{href}"' in page and (tmp_path / href).exists() for href in named)
    assert main(["leaderboard", "--leaderboard", str(tmp_path), "build", "--media"]) == 0
    assert "0 videos drawn" in capsys.readouterr().out
