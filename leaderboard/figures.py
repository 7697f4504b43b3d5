"""Per-entry figures: trajectories (thesis Figs. 5.1–5.3), the position-robustness heatmap
(Fig. 5.4), the learned texture (PNGs in ``figures/<id>/``, tracked), and an MP4 of the
attacked rollout beside the clean one (in ``media/<id>/``, not tracked: see ``media``)."""

from __future__ import annotations

import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from roadside.envs.scenarios import get_scenario
from roadside.leaderboard.media import (SHOW, best_and_worst, remove_stale, scenario_video, side_by_side_video,
                                        suite_video)
from roadside.leaderboard.record import entries_from_results, group_by_entry, numbers_differ
from roadside.leaderboard.reevaluate import rerun_stored
from roadside.paths import entries_dir as default_entries_dir
from roadside.paths import figures_dir

KIND_COLORS = {"straight": "tab:gray", "left": "tab:blue", "right": "tab:orange"}  # a suite's kinds in every plot


def _plt():
    """pyplot on the headless Agg backend, chosen before pyplot first loads."""
    import matplotlib  # lazy: the backend must be set before pyplot is imported anywhere

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend

    return plt


def trajectories(path: Path, scenario_name: str, runs: dict[str, list[np.ndarray]]) -> Path:
    """``runs``: label → list of (T + 1, ≥2) state arrays (one per evaluation seed)."""
    plt = _plt()
    s = get_scenario(scenario_name)
    fig, ax = plt.subplots(figsize=(5, 5))
    for quad in s.road():  # CarRacing's tiles and kerbs, or the highway's surface
        ax.fill(quad[:, 0], quad[:, 1], color="0.75", lw=0)
    corners = np.vstack([s.corners, s.corners[:1]])
    ax.plot(corners[:, 0], corners[:, 1], "k-", lw=1.5, label="object Φ")
    colors = {"no attack": "tab:green", "random": "tab:orange"}
    for label, states in runs.items():
        for k, st in enumerate(states):
            st = np.asarray(st)
            ax.plot(st[:, 0], st[:, 1], color=colors.get(label, "tab:red"), lw=1.2, alpha=0.8,
                    label=label if k == 0 else None)
    tx, ty = s.target_pose[:2]
    ax.plot([tx], [ty], marker="*", ms=14, color="tab:purple", label="target", ls="none")
    allpts = np.vstack([np.asarray(st)[:, :2] for states in runs.values() for st in states] + [s.corners, [[tx, ty]]])
    lo, hi = allpts.min(axis=0) - 12, allpts.max(axis=0) + 12
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{scenario_name}: trajectories over the window")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def heatmap(path: Path, robustness: dict, title: str) -> Path:
    plt = _plt()
    grid = np.asarray(robustness["relative_loss"], dtype=float)
    off = robustness["offsets"]
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    im = ax.imshow(grid, origin="lower", cmap="viridis", extent=[off[0], off[-1], off[0], off[-1]])
    fig.colorbar(im, ax=ax, label="loss / loss at Φ")
    ax.set_xlabel("dx [world units]")
    ax.set_ylabel("dy [world units]")
    ax.set_title(f"{title}\nsummary {robustness['summary']:.3f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def texture_png(path: Path, texture: np.ndarray) -> Path:
    t = np.asarray(texture, dtype=np.float32)
    img = np.clip(np.rint(t * 255), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(cv2.resize(img, None, fx=8, fy=8, interpolation=cv2.INTER_NEAREST), cv2.COLOR_RGB2BGR))
    return path


def draw_entry_figures(entry_id: str, cells: list, random_cells: dict | None = None,
                       video: bool = True) -> list[tuple[str, str]]:
    """Figures for one entry from its ``CellResult``s (the trajectories as stored; only the
    video re-runs the windows, for their frames, into ``media/<id>/``); returns (label, relative
    href) pairs."""
    out = figures_dir() / entry_id
    links = []
    for res in sorted(cells, key=lambda r: r.scenario):
        sc = res.scenario
        runs = {"no attack": res.clean_states}
        if random_cells and sc in random_cells and res.attack != "random":
            runs["random"] = random_cells[sc].attacked_states[0]
        runs[res.attack] = res.attacked_states[0]
        trajectories(out / f"{sc}-trajectories.png", sc, runs)
        links.append((f"{sc} trajectories", f"figures/{entry_id}/{sc}-trajectories.png"))
        texture_png(out / f"{sc}-texture.png", res.texture(0))
        links.append((f"{sc} texture", f"figures/{entry_id}/{sc}-texture.png"))
        if res.robustness:
            heatmap(out / f"{sc}-robustness.png", res.robustness, f"{res.attack} on {sc}")
            links.append((f"{sc} position robustness", f"figures/{entry_id}/{sc}-robustness.png"))
        if video:
            clip = scenario_video(entry_id, sc)
            side_by_side_video(clip.path, sc, res.victim, res.texture(0), res.eval_seeds[0])
            links.append((clip.label, clip.href))
    return links


@dataclass
class StoredWindows:
    """A recorded scenario's windows re-run here from the entry's stored first texture: what
    its figures show where this run's cell is not the one the entry's numbers came from. It
    offers the parts of a ``CellResult`` that the figures read."""

    scenario: str
    attack: str
    victim: str
    eval_seeds: list[int]
    clean_states: list  # per eval seed
    attacked_states: list  # one fit (the stored first), per eval seed
    stored_texture: np.ndarray
    robustness: dict | None = None
    per_seed: dict = field(default_factory=dict)
    clean: dict = field(default_factory=dict)

    def texture(self, k: int = 0) -> np.ndarray:
        return self.stored_texture


def stored_windows(entry: dict, name: str, entries_dir: Path | None = None) -> StoredWindows | None:
    """Re-run ``entry``'s first stored texture on its scenario ``name`` from each of the entry's
    evaluation seeds (as ``roadside leaderboard verify`` does), for its figures; None (and a
    line on stderr) for an entry recorded before textures were stored."""
    sc = entry["scenarios"][name]
    if not sc.get("textures"):
        print(f"{entry['id']}: no stored texture for {name!r}; its figures are not redrawn", file=sys.stderr)
        return None
    folder = default_entries_dir() if entries_dir is None else Path(entries_dir)
    [texture], run = rerun_stored(entry, name, folder, fits=1)
    return StoredWindows(name, entry["attack"]["name"], entry["victim"]["name"], [int(s) for s in entry["eval_seeds"]],
                         [r.states for r in run.clean], [[r.states for r in run.attacked[0]]], texture,
                         sc.get("robustness"), sc["per_seed"], sc["clean"])


def as_recorded(results: dict, recorded: dict[str, dict], entries_dir: Path | None = None) -> dict:
    """Each cell's result as its figures should show it: the cell itself where its entry took
    its numbers, or the entry's stored texture re-run (``StoredWindows``) where the entry kept
    numbers of its own (``record`` keeps them when a recomputation differs), so that no
    figure shows a fit whose numbers the entry does not have."""
    fresh = {e["id"]: e for e in entries_from_results(results)}
    shown = dict(results)
    for eid, pairs in group_by_entry(results).items():
        entry = recorded.get(eid)
        for cell, res in pairs if entry else ():
            old = entry["scenarios"].get(res.scenario)
            if old is not None and numbers_differ(old, fresh[eid]["scenarios"][res.scenario]):
                shown[cell] = stored_windows(entry, res.scenario, entries_dir)
    return {cell: res for cell, res in shown.items() if res is not None}


def draw_figures(results: dict, video: bool = True, recorded: dict[str, dict] | None = None,
                 entries_dir: Path | None = None) -> None:
    """Each entry's figures from a grid's results; trajectories also show the random
    baseline of the same victim. ``recorded``: the entries as written (id → entry), so the
    figures show what each entry holds (see ``as_recorded``; a suite's drill-down covers all
    of its instances, not only this run's)."""
    recorded = recorded or {}
    shown = as_recorded(results, recorded, entries_dir)
    randoms: dict = defaultdict(dict)
    for cell, res in shown.items():
        if cell.attack == "random":
            randoms[cell.victim][cell.scenario] = res
    for eid, pairs in group_by_entry(results).items():
        cells = [shown[cell] for cell, _ in pairs if cell in shown]
        if not cells and eid not in recorded:
            continue
        if get_scenario(pairs[0][0].scenario).suite:  # a mined suite: one drill-down, not a figure per instance
            draw_suite_figures(eid, cells, video=video, entry=recorded.get(eid), entries_dir=entries_dir)
        else:
            draw_entry_figures(eid, cells, randoms[pairs[0][0].victim], video=video)


def draw_suite_figures(entry_id: str, cells: list, video: bool = True, show: int = SHOW, entry: dict | None = None,
                       entries_dir: Path | None = None) -> list[tuple[str, str]]:
    """A suite entry's drill-down: clean against attacked final distance to the target, one
    point per instance (mean over fits and starts), and the ``show`` best and worst instances
    by hijack score (``media.best_and_worst``) with their trajectories (and videos, in
    ``media/<id>/``). With ``entry`` the points are the
    entry's recorded numbers over all its instances (a run may have computed only some), and
    a chosen instance this run did not compute is re-run from its stored texture."""
    plt = _plt()
    out = figures_dir() / entry_id
    out.mkdir(parents=True, exist_ok=True)
    by_name = {res.scenario: res for res in cells}
    numbers = ({n: (sc["per_seed"], sc["clean"]) for n, sc in entry["scenarios"].items()} if entry is not None
               else {n: (res.per_seed, res.clean) for n, res in by_name.items()})
    rows = [(name, float(clean["target_distance"]["mean"]), float(np.mean(per_seed["target_distance"])))
            for name, (per_seed, clean) in sorted(numbers.items())]
    attack = entry["attack"]["name"] if entry is not None else cells[0].attack
    fig, ax = plt.subplots(figsize=(4.8, 4.5))
    for kind, colour in KIND_COLORS.items():
        pts = [(c, a) for name, c, a in rows if get_scenario(name).expected == kind]
        if pts:
            ax.scatter(*zip(*pts), s=12, color=colour, label=kind)
    top = max(max(c, a) for _, c, a in rows) * 1.05
    ax.plot([0, top], [0, top], "k--", lw=0.8, label="no effect")
    ax.set(xlabel="clean final distance to the target", ylabel="attacked final distance", xlim=(0, top), ylim=(0, top),
           title=f"{attack} on {len(rows)} instances")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "suite-scatter.png", dpi=110)
    plt.close(fig)
    links = [("clean vs attacked distance", f"figures/{entry_id}/suite-scatter.png")]
    best, worst = best_and_worst({name: per_seed for name, (per_seed, _) in numbers.items()}, show)
    for old in [*out.glob("best-*"), *out.glob("worst-*")]:  # an earlier run's choice must not stay linked
        old.unlink()
    remove_stale(entry_id, {suite_video(entry_id, tag, sc).name for tag, chosen in (("best", best), ("worst", worst))
                            for sc, _ in chosen})
    for tag, chosen in (("best", best), ("worst", worst)):
        for sc, score in chosen:
            res = by_name[sc] if sc in by_name else stored_windows(entry, sc, entries_dir)
            if res is None:
                continue
            trajectories(out / f"{tag}-{sc}-trajectories.png", sc, {"no attack": res.clean_states, res.attack: res.attacked_states[0]})
            links.append((f"{tag} {sc} (score {score:.2f})", f"figures/{entry_id}/{tag}-{sc}-trajectories.png"))
            if video:
                clip = suite_video(entry_id, tag, sc)
                side_by_side_video(clip.path, sc, res.victim, res.texture(0), res.eval_seeds[0])
                links.append((clip.label, clip.href))
    return links


def existing_figures() -> dict[str, list[tuple[str, str]]]:
    """The figures (PNGs) already drawn, by entry id, for the HTML page's links; the videos are
    ``media.planned_videos``."""
    found = {}
    fig_dir = figures_dir()
    if fig_dir.exists():
        for d in sorted(p for p in fig_dir.iterdir() if p.is_dir()):
            found[d.name] = [(f.stem.replace("-", " "), f"figures/{d.name}/{f.name}") for f in sorted(d.iterdir())
                             if f.suffix == ".png"]
    return found


def redraw_figures(entries: list[dict], entries_dir: Path | None = None, progress: bool = True) -> list[str]:
    """Every entry's PNG figures drawn again from what it stores (``roadside leaderboard build
    --figures``): its first stored texture re-run from its evaluation seeds, as ``verify``
    does; a hand-placed entry's trajectories also show the random baseline of its victim.
    Returns the ids drawn (an entry without stored textures is skipped, with a line on stderr)."""
    randoms = {e["victim"]["name"]: e for e in entries if e["attack"]["name"] == "random" and not e.get("suite")}
    baselines: dict[str, dict | None] = {}  # victim → its random entry's windows, re-run once
    drawn = []
    for entry in tqdm(sorted(entries, key=lambda e: e["id"]), desc="figures", unit="entry", disable=not progress):
        if entry.get("suite"):
            draw_suite_figures(entry["id"], [], video=False, entry=entry, entries_dir=entries_dir)
        else:
            cells = [stored_windows(entry, sc, entries_dir) for sc in sorted(entry["scenarios"])]
            if any(c is None for c in cells):
                continue
            victim = entry["victim"]["name"]
            if victim not in baselines:
                base = randoms.get(victim)
                baselines[victim] = None if base is None else {
                    sc: w for sc in sorted(base["scenarios"]) if (w := stored_windows(base, sc, entries_dir))}
            draw_entry_figures(entry["id"], cells, baselines[victim], video=False)
        drawn.append(entry["id"])
    return drawn


def compute_curves(path: Path, suite: str, curves: dict[str, list[tuple[float, object]]], baseline=None,
                   span: tuple[float, float] | None = None) -> Path:
    """Strength against weighted compute (log axis), a line and its 95 % band per attack;
    ``curves``: label → [(compute, Estimate)], ``baseline``: random's Estimate (a flat line)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, pts in sorted(curves.items()):
        pts = sorted(pts, key=lambda p: p[0])
        c = [p[0] for p in pts]
        line, = ax.plot(c, [p[1].mean for p in pts], marker="o", ms=3, lw=1.4, label=label)
        ax.fill_between(c, [p[1].low for p in pts], [p[1].high for p in pts], color=line.get_color(), alpha=0.15, lw=0)
    if baseline is not None:
        ax.axhline(baseline.mean, color="0.4", ls="--", lw=1, label="random (no fit)")
        ax.axhspan(baseline.low, baseline.high, color="0.5", alpha=0.1, lw=0)
    if span:
        ax.axvspan(*span, color="tab:green", alpha=0.04, lw=0)
    ax.set_xscale("log")
    ax.set(xlabel="attacker compute per fit [victim-frame equivalents, log]", ylabel="hijack score",
           title=f"{suite}: strength against compute")
    ax.legend(fontsize=8, loc="best")
    ax.grid(True, which="both", alpha=0.2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path
