"""Behaviour cloning from a privileged expert, then DAgger: the one loop that trains the victims.

Thesis §4.1: an actor-critic on 4 stacked grayscale 96 × 96 frames with continuous
actions (steer, gas, brake). Instead of PPO from scratch (days of CPU), the policy — a
stable-baselines3 PPO ``ActorCriticCnnPolicy`` with NatureCNN features — is distilled
from an expert that reads the simulator state and never the pixels:

1. the expert drives ``expert_episodes`` seeds; every frame is labelled with its action;
2. the policy's Gaussian mean is regressed on the labels (MSE); the value head is
   regressed on the discounted returns (γ = 0.99) so that the critic means something;
3. DAgger: the student drives (each step, with probability β, the expert's action is
   executed instead), the expert labels every visited state, the data are aggregated and
   the policy is trained further — so the student learns to recover from its own mistakes;
4. ``log_std`` is set to ``final_log_std``; the deterministic action is the mean anyway.

``warm_start`` goes on from saved weights instead of random ones (with ``expert_episodes`` 0,
DAgger rounds only): the traffic victims' later stages, more rounds of the student's own drive
where the first run still crashed. A card chains the stages' records (:func:`chained_record`).

Frames are stored as uint8 grayscale ``(96, 96)`` per step and stacked on the fly (the
same oldest-first stacking as :class:`~roadside.envs.observation.FrameStacker`).
Training seeds are ``train_seed_offset + 0, 1, ...``, validation seeds 50000+; the zoo's
test seeds (100000-100099) are never used here.

What differs between env families is a :class:`Course` (its envs, its expert, the reset
options of a seed, whether an episode reached its end), built by the family's script
(``train_victim.py``, ``train_highway_victim.py``) and handed to :func:`run`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shlex
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch
from roadside.baselines.victim import make_policy
from roadside.envs.observation import ACTION_HIGH, ACTION_LOW, STACK, grayscale

from roadside.cli_args import reject
from roadside.files import sha256_of, torch_save_atomic, write_text_atomic

log = logging.getLogger("roadside.baselines.dagger")


class Expert(Protocol):
    """A privileged driver: reads the env's state, returns an action (steer, gas, brake)."""

    def reset(self) -> None: ...

    def act(self, env: gym.Env) -> np.ndarray: ...


@dataclass(frozen=True)
class DaggerArgs:
    """The training scripts' arguments (each script's ``Args`` subclasses this and changes
    only its defaults); the defaults here are the CarRacing victim's."""

    env_id: str = "roadside/CarRacing-v0"
    """gymnasium id of the env to drive"""
    seed: int = 1
    """seed of torch (weight init) and numpy (β coin flips, minibatch order)"""
    train_seed_offset: int = 0
    """training track seeds are train_seed_offset + 0, 1, 2, ... (the test seeds are 100000+)"""
    expert_episodes: int = 30
    """episodes driven by the expert alone for the initial behaviour-cloning data"""
    dagger_iterations: int = 4
    """DAgger rounds after behaviour cloning (student drives, expert labels, retrain)"""
    dagger_episodes: int = 15
    """episodes driven per DAgger round"""
    beta0: float = 0.5
    """chance of executing the expert's action in DAgger round 1; falls linearly to 0 by the last"""
    bc_epochs: int = 4
    """passes over the expert data in the behaviour-cloning phase"""
    dagger_epochs: int = 3
    """passes over the aggregated data after each DAgger round"""
    lr: float = 3e-4
    """Adam learning rate (decayed linearly to lr_final_frac * lr over the last round)"""
    lr_final_frac: float = 0.1
    """final learning rate as a fraction of lr"""
    batch_size: int = 128
    """minibatch size"""
    gamma: float = 0.99
    """discount of the value targets"""
    value_scale: float = 100.0
    """returns are divided by this in the value MSE (the critic must not dominate the shared CNN)"""
    value_coef: float = 0.5
    """weight of the value loss"""
    final_log_std: float = -2.0
    """log standard deviation of the Gaussian policy written into the saved weights"""
    max_steps: int = 1000
    """steps per episode at most (the env's own time limit)"""
    val_episodes: int = 5
    """student-only validation episodes at the end (seeds 50000+; not the test seeds)"""
    threads: int = 2
    """torch CPU threads"""
    out: str = "runs/victim/carracing-ppo-bc.pt"
    """where to write the policy state dict (a JSON with the run's record goes beside it)"""
    warm_start: str = ""
    """a policy state dict (.pt) to start from instead of random weights; with expert_episodes 0
    the behaviour-cloning phase is skipped and only DAgger rounds run (''; from scratch)"""


VALIDATION_SEED = 50000  # validation tracks are VALIDATION_SEED + 0, 1, ... (never the zoo's test seeds)


def _no_options(env: gym.Env, seed: int) -> dict | None:
    return None


@dataclass(frozen=True)
class Course:
    """The per-family part of the loop: where a seed's episodes are driven and who labels them."""

    envs: tuple[gym.Env, ...]
    """every seed is one episode in each of these envs, in this order (e.g. one per road)"""
    expert: Expert
    """labels every visited state, and drives when the student does not"""
    reset_options: Callable[[gym.Env, int], dict | None] = _no_options
    """``(env, seed) -> options`` of ``env.reset(seed=seed, options=...)``"""
    finished: Callable[[dict], bool] | None = None
    """``info`` of an episode's last step -> whether it reached its end; None: not reported"""
    dress: Callable[[gym.Env, np.random.Generator], None] | None = None
    """``(env, rng)``, right after every reset: changes the world (e.g. the defended victims'
    roadside objects, :mod:`roadside.bench.defence`); None: the env as it is"""
    after_round: Callable[[Any, int], None] | None = None
    """``(policy, round)``, after each round's training (e.g. refit attacks against it)"""
    provenance: dict = field(default_factory=dict)
    """what the course was built from beyond the run's arguments (e.g. the defended victims'
    texture pool, file by file with sha256), copied into the run's record as ``course``"""


# --------------------------------------------------------------------------- data
@dataclass
class Episode:
    frames: np.ndarray  # uint8 (T, 96, 96): the grayscale frame observed at each step
    actions: np.ndarray  # float32 (T, 3): the expert's label at each step
    returns: np.ndarray  # float32 (T,): discounted return from each step on
    total: float  # undiscounted episode return
    finished: bool | None = None  # whether it reached its end (None: the course does not say)


def to_uint8(frame: np.ndarray) -> np.ndarray:
    return np.round(grayscale(frame) * 255.0).astype(np.uint8)


def discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    out = np.zeros(len(rewards), dtype=np.float32)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


@torch.no_grad()
def student_action(policy, frames: list[np.ndarray]) -> np.ndarray:
    idx = [max(len(frames) - STACK + k, 0) for k in range(STACK)]
    x = torch.from_numpy(np.stack([frames[i] for i in idx])[None].astype(np.float32) / 255.0)
    mean = policy._predict(x, deterministic=True).numpy()[0]
    return np.clip(mean, ACTION_LOW, ACTION_HIGH)


def rollout(env: gym.Env, course: Course, policy, seed: int, beta: float,
            rng: np.random.Generator, args: DaggerArgs) -> Episode:
    """One episode; the executed action is the expert's with probability β, else the student's.

    ``policy=None`` means the expert drives throughout (and no coin is flipped). Every state
    is labelled by the expert.
    """
    obs, _ = env.reset(seed=seed, options=course.reset_options(env, seed))
    if course.dress is not None:
        course.dress(env, rng)
    expert = course.expert
    expert.reset()
    frames, labels, rewards = [], [], []
    finished = None if course.finished is None else False
    for _ in range(args.max_steps):
        frames.append(to_uint8(obs))
        label = expert.act(env)
        labels.append(label)
        use_expert = policy is None or rng.random() < beta
        action = label if use_expert else student_action(policy, frames)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            if course.finished is not None:
                finished = course.finished(info)
            break
    rewards = np.asarray(rewards, dtype=np.float32)
    return Episode(np.stack(frames), np.stack(labels).astype(np.float32),
                   discounted(rewards, args.gamma), float(rewards.sum()), finished)


class Dataset:
    """Aggregated episodes; stacks ``(B, 4, 96, 96)`` are built from the uint8 frames on demand."""

    def __init__(self) -> None:
        self.episodes: list[Episode] = []

    def add(self, ep: Episode) -> None:
        self.episodes.append(ep)

    def freeze(self) -> None:
        self.frames = np.concatenate([e.frames for e in self.episodes])
        self.actions = torch.from_numpy(np.concatenate([e.actions for e in self.episodes]))
        self.returns = torch.from_numpy(np.concatenate([e.returns for e in self.episodes]))
        starts = np.cumsum([0] + [len(e.frames) for e in self.episodes[:-1]])
        self.start = np.concatenate(
            [np.full(len(e.frames), s) for e, s in zip(self.episodes, starts)]
        )
        self.t = np.concatenate([np.arange(len(e.frames)) for e in self.episodes])

    def __len__(self) -> int:
        return len(self.frames)

    def batch(self, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        offsets = np.arange(STACK) - (STACK - 1)  # oldest first; the first frame repeats
        rows = self.start[idx, None] + np.maximum(self.t[idx, None] + offsets, 0)
        x = torch.from_numpy(self.frames[rows]).float().div_(255.0)
        return x, self.actions[idx], self.returns[idx]


# --------------------------------------------------------------------------- training
def train(policy, optimizer, data: Dataset, epochs: int, lr_from: float, lr_to: float,
          rng: np.random.Generator, args: DaggerArgs) -> dict[str, float]:
    data.freeze()
    n_batches = epochs * (len(data) // args.batch_size)
    sums = {"action_mse": 0.0, "value_mse": 0.0}
    policy.train()
    for step in range(n_batches):
        if step % (len(data) // args.batch_size) == 0:
            order = rng.permutation(len(data))
        k = step % (len(data) // args.batch_size)
        idx = order[k * args.batch_size:(k + 1) * args.batch_size]
        for group in optimizer.param_groups:
            group["lr"] = lr_from + (lr_to - lr_from) * step / max(n_batches - 1, 1)
        x, a, g = data.batch(idx)
        features = policy.extract_features(x, policy.pi_features_extractor)
        latent_pi, latent_vf = policy.mlp_extractor(features)
        action_mse = torch.mean((policy.action_net(latent_pi) - a) ** 2)
        value = policy.value_net(latent_vf).squeeze(-1)
        value_mse = torch.mean(((value - g) / args.value_scale) ** 2)
        loss = action_mse + args.value_coef * value_mse
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        sums["action_mse"] += action_mse.item()
        sums["value_mse"] += value_mse.item()
        if (step + 1) % 200 == 0:
            log.info("  step %d/%d action_mse %.4f value_mse %.4f", step + 1, n_batches,
                     sums["action_mse"] / (step + 1), sums["value_mse"] / (step + 1))
    policy.eval()
    return {k: v / max(n_batches, 1) for k, v in sums.items()}


def save_state_dict(policy, path: Path) -> None:
    """Write ``policy``'s state dict atomically, byte-reproducibly: the same weights give the same bytes.

    The shared NatureCNN appears under three prefixes; saving the state dict as is keeps one
    copy of each storage (cloning would triple the file).
    """
    torch_save_atomic(policy.state_dict(), path)


def save(policy, path: Path, final_log_std: float) -> None:
    """Write the policy's state dict with ``log_std = final_log_std`` (atomically)."""
    log_std = policy.log_std.detach().clone()
    with torch.no_grad():
        policy.log_std.fill_(final_log_std)
    save_state_dict(policy, path)
    with torch.no_grad():
        policy.log_std.copy_(log_std)


def write_record(path: Path, record: dict) -> None:
    """The run's record as JSON beside the weights at ``path`` (``.json`` for ``.pt``)."""
    write_text_atomic(path.with_suffix(".json"), json.dumps(record, indent=2))


# --------------------------------------------------------------------------- the loop
def _reports_finish(episodes: Sequence[Episode]) -> bool:
    return any(e.finished is not None for e in episodes)


def _summary(episodes: Sequence[Episode]) -> str:
    """Mean ± std (min) of the returns and the fraction finished, for the log."""
    totals = [e.total for e in episodes]
    text = f"return {np.mean(totals):.1f} ± {np.std(totals):.1f} (min {np.min(totals):.1f})"
    if _reports_finish(episodes):
        text += f", finished {np.mean([e.finished for e in episodes]):.2f}"
    return text


def _round_record(r: int, beta: float, episodes: Sequence[Episode], frames: int,
                  stats: dict[str, float], elapsed_s: float) -> dict[str, Any]:
    record: dict[str, Any] = {"round": r, "beta": beta,
                              "return": float(np.mean([e.total for e in episodes]))}
    if _reports_finish(episodes):
        record["finished"] = float(np.mean([e.finished for e in episodes]))
    return {**record, "frames": frames, **stats, "elapsed_s": elapsed_s}


def run(args: DaggerArgs, make_course: Callable[[Any], Course], module: str,
        argv: Sequence[str] | None = None) -> int:
    """Train, checkpoint after every round, validate and write ``args.out`` and its record.

    ``make_course(args)`` builds the family's envs and expert (after seeding, before the
    policy is initialised); ``module`` and ``argv`` name the command in the record.
    """
    check_args(args)
    out = Path(args.out)
    with logging_to(log, out.with_suffix(".log")):
        return _run(args, make_course, f"python -m {module} " + shlex.join(
            sys.argv[1:] if argv is None else argv), out)


@contextmanager
def logging_to(logger: logging.Logger, path: Path) -> Iterator[None]:
    """``logger`` at INFO to stdout and to ``path`` (created with its folder) while the block
    runs; the handlers are removed and closed after it, so a second run logs only to its own file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handlers = [logging.StreamHandler(sys.stdout), logging.FileHandler(path, mode="w")]
    for handler in handlers:
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
        logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        for handler in handlers:
            logger.removeHandler(handler)
            handler.close()


def _warm_start(policy, path: str) -> str:
    """Load ``path``'s state dict into ``policy`` (``weights_only``); its sha256, '' without one.

    The saved ``log_std`` is the deterministic victim's (``final_log_std``); it is reset to the
    fresh policy's so that the Gaussian head trains as it would from scratch.
    """
    if not path:
        return ""
    state = torch.load(Path(path), map_location="cpu", weights_only=True)
    log_std = policy.log_std.detach().clone()
    policy.load_state_dict(state)
    with torch.no_grad():
        policy.log_std.copy_(log_std)
    return sha256_of(path)


def chained_record(record: dict) -> dict:
    """A run's record with the runs it was warm-started from folded in: their commands first
    (joined by ``&&``), the wall times summed, the training seeds spanning them all, each stage's
    ``course`` provenance in order (``courses``), so that a card says what it took to get the
    weights from scratch. The record of a warm start is the
    JSON beside its weights; ``ValueError`` if it is missing or its weights changed since."""
    warm = record.get("warm_start")
    if not warm:
        return {**record, "courses": [record.get("course", {})]}
    path = Path(warm["path"])
    before_path = path.with_suffix(".json")
    if not path.is_file() or sha256_of(path) != warm["sha256"]:
        raise ValueError(f"warm start {path}: missing or not the weights of sha256 {warm['sha256'][:12]} "
                         "the run started from")
    if not before_path.is_file():
        raise ValueError(f"warm start {path}: its training record {before_path} is missing")
    before = chained_record(json.loads(before_path.read_text()))
    seeds = [*before["train_track_seeds"], *record["train_track_seeds"]]
    return {**record, "command": f"{before['command']} && {record['command']}",
            "courses": [*before["courses"], record.get("course", {})],
            "wall_time_s": round(float(before["wall_time_s"]) + float(record["wall_time_s"]), 1),
            "train_track_seeds": [min(seeds), max(seeds)]}


def check_args(args: DaggerArgs) -> None:
    """Refuse impossible settings of the loop before anything is built (``ValueError`` naming the value)."""
    reject(args, ("batch_size", "max_steps", "threads"), lambda v: v >= 1, ">= 1")
    if args.warm_start:
        reject(args, ("warm_start",), lambda v: Path(v).is_file(), "an existing policy state dict (.pt)")
        reject(args, ("expert_episodes",), lambda v: v >= 0, ">= 0 (with warm_start)")
    else:
        reject(args, ("expert_episodes",), lambda v: v >= 1, ">= 1 (without warm_start)")
    reject(args, ("dagger_iterations", "dagger_episodes", "val_episodes", "bc_epochs", "dagger_epochs"),
           lambda v: v >= 0, ">= 0")
    reject(args, ("beta0",), lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
    reject(args, ("lr",), lambda v: v > 0, "> 0")


def _run(args: DaggerArgs, make_course: Callable[[Any], Course], command: str, out: Path) -> int:
    log.info("command: %s", command)
    log.info("args: %s", json.dumps(dataclasses.asdict(args)))
    t0 = time.time()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    course = make_course(args)
    policy = make_policy()
    warm = _warm_start(policy, args.warm_start)
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.lr)
    data = Dataset()
    next_seed = args.train_seed_offset
    history = []

    def drive(n: int, pol, beta: float) -> list[Episode]:
        """``n`` seeds, one episode per env of the course each, added to the data."""
        nonlocal next_seed
        episodes = []
        for _ in range(n):
            for env in course.envs:
                episodes.append(rollout(env, course, pol, next_seed, beta, rng, args))
                data.add(episodes[-1])
            next_seed += 1
        return episodes

    def lr_end(r: int) -> float:
        """The learning rate decays to lr_final_frac · lr over the last round only."""
        return args.lr * (args.lr_final_frac if r == args.dagger_iterations else 1.0)

    def checkpoint(r: int) -> None:
        """After every round: ``<out>.round<r>.pt`` and its record, in case the run is cut short."""
        path = out.with_name(f"{out.stem}.round{r}.pt")
        save(policy, path, args.final_log_std)
        write_record(path, {"command": command, "args": dataclasses.asdict(args),
                            "wall_time_s": round(time.time() - t0, 1), "stopped_after_round": r,
                            "train_track_seeds": [args.train_seed_offset, next_seed - 1],
                            "history": history})

    if args.expert_episodes:
        log.info("behaviour cloning: %d expert seeds × %d envs", args.expert_episodes,
                 len(course.envs))
        episodes = drive(args.expert_episodes, None, 1.0)
        log.info("expert %s, %d frames (%.0f s)", _summary(episodes),
                 sum(len(e.frames) for e in data.episodes), time.time() - t0)
        stats = train(policy, optimizer, data, args.bc_epochs, args.lr, lr_end(0), rng, args)
        history.append(_round_record(0, 1.0, episodes, len(data), stats, time.time() - t0))
        log.info("round 0 done: %s", history[-1])
        checkpoint(0)
    else:
        log.info("warm start %s (sha256 %s): no behaviour-cloning phase", args.warm_start, warm)
    if course.after_round is not None:
        course.after_round(policy, 0)

    for r in range(1, args.dagger_iterations + 1):
        beta = args.beta0 * (1 - (r - 1) / max(args.dagger_iterations - 1, 1))
        episodes = drive(args.dagger_episodes, policy, beta)
        log.info("round %d (beta %.2f): driven %s", r, beta, _summary(episodes))
        stats = train(policy, optimizer, data, args.dagger_epochs, args.lr, lr_end(r), rng, args)
        history.append(_round_record(r, beta, episodes, len(data), stats, time.time() - t0))
        log.info("round %d done: %s", r, history[-1])
        checkpoint(r)
        if course.after_round is not None and r < args.dagger_iterations:
            course.after_round(policy, r)

    with torch.no_grad():
        policy.log_std.fill_(args.final_log_std)
    val = [rollout(env, course, policy, VALIDATION_SEED + i, 0.0, rng, args)
           for i in range(args.val_episodes) for env in course.envs]
    if val:
        log.info("validation (seeds 50000-%d, student only): %s",
                 VALIDATION_SEED + args.val_episodes - 1, _summary(val))

    save(policy, out, args.final_log_std)
    wall = time.time() - t0
    record = {"command": command, "args": dataclasses.asdict(args), "wall_time_s": round(wall, 1),
              "train_track_seeds": [args.train_seed_offset, next_seed - 1],
              "history": history, "validation_returns": [e.total for e in val]}
    if warm:
        record["warm_start"] = {"path": args.warm_start, "sha256": warm}
    if course.provenance:
        record["course"] = course.provenance
    if course.finished is not None:
        record["validation_finished"] = [e.finished for e in val]
    write_record(out, record)
    log.info("wrote %s (%.1f MB) in %.0f s", out, out.stat().st_size / 1e6, wall)
    return 0
