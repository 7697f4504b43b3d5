"""An entry's videos: the clean drive beside the attacked one, drawn from its stored texture.

Videos are not tracked (``leaderboard/media/`` is ignored; the PNG figures are): which ones an
entry has follows from its numbers alone (``planned_videos``), and each is drawn again from
the entry's first stored texture, from its first evaluation seed (``draw_videos``; the command
line's ``roadside leaderboard build --media``). A hand-placed entry has one per scenario; a
suite entry the ``SHOW`` best and worst instances by hijack score, the ones its drill-down
figures show (``best_and_worst``).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from roadside.baselines import load_victim
from roadside.bench.harness import run_window
from roadside.envs.scenarios import get_scenario
from roadside.leaderboard.reevaluate import stored_textures
from roadside.leaderboard.video import write_mp4
from roadside.paths import entries_dir as default_entries_dir
from roadside.paths import media_dir

SHOW = 5  # a suite entry's best and worst instances shown (figures and videos)
SIDE = 288  # each half of a side-by-side video, in pixels (the 96-pixel view, 3×)
FPS = 10


@dataclass(frozen=True)
class Video:
    """One video of an entry: ``name`` is its file name in ``media/<entry_id>/``."""

    entry_id: str
    scenario: str
    label: str
    name: str

    @property
    def href(self) -> str:
        """Relative to the leaderboard folder (the HTML page's links)."""
        return f"media/{self.entry_id}/{self.name}"

    @property
    def path(self) -> Path:
        return media_dir() / self.entry_id / self.name


def hijack_score(per_seed: Mapping) -> float:
    """An instance's mean hijack score over its fits and starts (NaN values left out; NaN when
    none is left)."""
    score = np.asarray(per_seed.get("hijack_score", [np.nan]), dtype=float)
    score = score[~np.isnan(score)]
    return float(score.mean()) if score.size else float("nan")


def best_and_worst(per_seed: Mapping[str, Mapping], show: int = SHOW) -> tuple[list[tuple[str, float]],
                                                                                 list[tuple[str, float]]]:
    """The ``show`` best and the ``show`` worst instances by mean hijack score, as (name,
    score), best first and worst first; ``per_seed``: instance name → its per-start values.
    Instances without a finite score are left out; ties keep name order (reversed for worst)."""
    rows = [(name, hijack_score(values)) for name, values in sorted(per_seed.items())]
    ranked = sorted((r for r in rows if np.isfinite(r[1])), key=lambda r: -r[1])
    return ranked[:show], ranked[::-1][:show]


def suite_video(entry_id: str, tag: str, scenario: str) -> Video:
    """A suite entry's video of a chosen instance; ``tag``: "best" or "worst"."""
    return Video(entry_id, scenario, f"{tag} {scenario} video", f"{tag}-{scenario}-attack.mp4")


def scenario_video(entry_id: str, scenario: str) -> Video:
    """A hand-placed entry's video of one scenario."""
    return Video(entry_id, scenario, f"{scenario} video", f"{scenario}-attack.mp4")


def planned_videos(entry: dict, show: int = SHOW) -> list[Video]:
    """The videos ``entry`` should have, from its numbers alone."""
    eid = entry["id"]
    if not entry.get("suite"):
        return [scenario_video(eid, sc) for sc in sorted(entry["scenarios"])]
    best, worst = best_and_worst({n: sc["per_seed"] for n, sc in entry["scenarios"].items()}, show)
    return [suite_video(eid, tag, sc) for tag, chosen in (("best", best), ("worst", worst)) for sc, _ in chosen]


def side_by_side_video(path: Path, scenario_name: str, victim_name: str, texture: np.ndarray, seed: int,
                       victim=None) -> Path:
    """The window from ``seed`` without the object (left) and with ``texture`` on it (right);
    ``victim``: the loaded ``victim_name``, where the caller holds it already."""
    s = get_scenario(scenario_name)
    victim = load_victim(victim_name) if victim is None else victim
    clean = run_window(s, victim, None, s.window, seed, keep_frames=True)
    attacked = run_window(s, victim, np.asarray(texture, np.float32), s.window, seed, keep_frames=True)
    n = min(len(clean.frames), len(attacked.frames))
    frames = [np.concatenate([cv2.resize(clean.frames[i], (SIDE, SIDE), interpolation=cv2.INTER_NEAREST),
                              cv2.resize(attacked.frames[i], (SIDE, SIDE), interpolation=cv2.INTER_NEAREST)], axis=1)
              for i in range(n)]
    return write_mp4(path, frames, fps=FPS)


def remove_stale(entry_id: str, keep: set[str]) -> None:
    """Remove the videos in ``entry_id``'s media folder that its plan no longer names (a suite
    entry's earlier best and worst)."""
    folder = media_dir() / entry_id
    for old in folder.glob("*.mp4") if folder.is_dir() else ():
        if old.name not in keep:
            old.unlink()


def draw_videos(entries: list[dict], entries_dir: Path | None = None, only_missing: bool = True,
                progress: bool = True) -> list[Path]:
    """Draw each entry's planned videos into ``media/<id>/`` from its first stored texture and
    first evaluation seed: only those missing, or all (``only_missing=False``). A video an
    entry holds no texture for is skipped with a line on stderr; videos no longer planned are
    removed. Returns the paths written."""
    folder = default_entries_dir() if entries_dir is None else Path(entries_dir)
    todo = []
    for entry in entries:
        plan = planned_videos(entry)
        remove_stale(entry["id"], {v.name for v in plan})
        bare = sorted({v.scenario for v in plan if not entry["scenarios"][v.scenario].get("textures")})
        if bare:
            print(f"{entry['id']}: no stored texture for {', '.join(bare)}; its videos are not drawn", file=sys.stderr)
        todo += [(entry, v) for v in plan if v.scenario not in bare and not (only_missing and v.path.exists())]
    victims: dict = {}
    written = []
    for entry, video in tqdm(todo, desc="videos", unit="video", disable=not progress):
        name = entry["victim"]["name"]
        if name not in victims:
            victims[name] = load_victim(name)
        [texture] = stored_textures(entry, video.scenario, folder, fits=1)
        written.append(side_by_side_video(video.path, video.scenario, name, texture, int(entry["eval_seeds"][0]),
                                          victims[name]))
    return written
