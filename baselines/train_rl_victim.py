"""Train a CarRacing victim by reinforcement learning: SB3 PPO on the env's own reward.

Thesis §4.1 trains a model-free actor-critic on the env's reward. PPO from random weights
needs millions of frames (days of CPU on this benchmark's 2-core machines), so this script
warm-starts PPO from a behaviour-cloned policy (``--init``, by default the shipped
``carracing-ppo-bc``): the same SB3 ``ActorCriticCnnPolicy`` on the same 4 × 96 × 96 grey
stacks, whose critic was regressed on discounted returns. PPO then trains actor and critic
on ``roadside/CarRacing-v0``'s reward, with γ = 0.99 and GAE λ = 0.95 as in the thesis.

Two things keep the warm start from being destroyed in the first updates:

- the value loss is weighted ``vf_coef`` = 5e-5 (returns are O(100), so the raw MSE would
  dominate the shared CNN; the BC loop weighs it the same way, ``value_scale`` 100);
- a small learning rate and clip range: the policy moves a little per update, and the
  exploration noise is the BC policy's own (log std −2, trainable).

Training tracks are seeds ``train_seed_offset + 0, 1, ...`` handed to the ``n_envs`` envs
at the first reset (SB3 then reseeds nothing: each env's generator draws its next tracks);
the zoo's test seeds (100000-100099) are never used. A checkpoint and its record are written
every ``checkpoint_every`` updates, in case the run is cut short.

Usage::

    python -m roadside.baselines.train_rl_victim --timesteps 200000 --out runs/rl/carracing-ppo-rl.pt
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from roadside.baselines import dagger
from roadside.baselines.evaluation import evaluate_victim
from roadside.baselines.victim import Victim
from roadside.baselines.zoo import TEST_SEEDS, get_entry
from roadside.cli_args import parse_dataclass, reject
from roadside.envs.observation import VictimObservation
from roadside.files import verified_path

log = logging.getLogger("roadside.baselines.train_rl_victim")


@dataclass(frozen=True)
class Args:
    """PPO's settings for the RL-trained CarRacing victim."""

    env_id: str = "roadside/CarRacing-v0"
    """gymnasium id of the env"""
    init: str = "carracing-ppo-bc"
    """the warm start: a zoo victim's name or a state-dict file ("" = random weights)"""
    seed: int = 2
    """seed of torch, of PPO and of the envs"""
    train_seed_offset: int = 20000
    """the envs' first tracks are seeds train_seed_offset + 0 .. n_envs-1 (test seeds are 100000+)"""
    timesteps: int = 200000
    """env steps of PPO in all"""
    n_envs: int = 4
    """envs stepped in lockstep"""
    n_steps: int = 512
    """steps per env between updates (an update sees n_envs × n_steps steps)"""
    batch_size: int = 128
    """PPO minibatch size"""
    n_epochs: int = 4
    """passes over each rollout"""
    lr: float = 2e-5
    """Adam learning rate (constant)"""
    clip_range: float = 0.1
    """PPO's ratio clip"""
    gamma: float = 0.99
    """discount"""
    gae_lambda: float = 0.95
    """GAE λ"""
    vf_coef: float = 5e-5
    """weight of the raw-return value MSE"""
    ent_coef: float = 0.0
    """entropy bonus"""
    max_grad_norm: float = 0.5
    """gradient clip"""
    freeze_features: bool = False
    """train only the heads (policy and value MLPs, action and value outputs, log std); the
    shared NatureCNN stays the warm start's"""
    critic_warmup: int = 0
    """the first N updates train the critic only (the actor's layers and log std frozen), so
    that the advantages are not the warm start's mismatched value estimate"""
    log_std: float = -2.0
    """log std of the exploration noise at the start, overriding the warm start's (trainable).
    The shipped victims act on the Gaussian's mean; a small noise keeps what PPO optimises (the
    noisy policy) close to what is tested (the mean)"""
    checkpoint_every: int = 10
    """updates between checkpoints"""
    val_episodes: int = 0
    """at each checkpoint, the deterministic policy's return on validation tracks 50000+ (never
    the test seeds); with > 0, ``out`` is the checkpoint with the best mean validation return
    among those past the critic warm-up (the warm start's own actor is never chosen)"""
    threads: int = 1
    """torch CPU threads"""
    out: str = "runs/rl/carracing-ppo-rl.pt"
    """where to write the policy state dict (the run's record goes beside it as .json)"""


def check_args(args: Args) -> None:
    """Refuse impossible settings before any env is built (``ValueError`` naming the value)."""
    reject(args, ("timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "checkpoint_every", "threads"),
           lambda v: v >= 1, "an integer >= 1")
    if (args.n_envs * args.n_steps) % args.batch_size:
        raise ValueError(f"--batch-size {args.batch_size} must divide n_envs × n_steps = "
                         f"{args.n_envs * args.n_steps}")
    reject(args, ("lr", "clip_range"), lambda v: v > 0, "> 0")
    reject(args, ("gamma", "gae_lambda"), lambda v: 0 < v <= 1, "in (0, 1]")
    reject(args, ("vf_coef", "ent_coef", "max_grad_norm", "critic_warmup", "val_episodes"), lambda v: v >= 0, ">= 0")
    reject(args, ("log_std",), lambda v: -10 <= v <= 2, "in [-10, 2]")
    if args.critic_warmup >= args.timesteps // (args.n_envs * args.n_steps):
        raise ValueError(f"--critic-warmup {args.critic_warmup} leaves no update for the actor: "
                         f"--timesteps {args.timesteps} gives {args.timesteps // (args.n_envs * args.n_steps)} updates")
    first, last = args.train_seed_offset, args.train_seed_offset + args.n_envs - 1
    if first <= TEST_SEEDS[-1] and last >= TEST_SEEDS[0]:
        raise ValueError(f"training tracks {first}-{last} overlap the zoo's test seeds "
                         f"{TEST_SEEDS[0]}-{TEST_SEEDS[-1]}")


def init_state(init: str) -> dict | None:
    """The warm start's state dict (a zoo victim, checksum verified, or a file), or None."""
    if not init:
        return None
    path = Path(init)
    if not path.is_file():
        entry = get_entry(init)  # KeyError listing the zoo's victims
        path = verified_path(Path(entry.zoo_dir) / entry.file, entry.sha256, f"victim {init!r}")
    return torch.load(path, map_location="cpu", weights_only=True)


def make_model(args: Args):
    venv = DummyVecEnv([lambda: Monitor(VictimObservation(gym.make(args.env_id)))
                        for _ in range(args.n_envs)])
    venv.seed(args.train_seed_offset)
    model = PPO("CnnPolicy", venv, learning_rate=args.lr, n_steps=args.n_steps,
                batch_size=args.batch_size, n_epochs=args.n_epochs, gamma=args.gamma,
                gae_lambda=args.gae_lambda, clip_range=args.clip_range, vf_coef=args.vf_coef,
                ent_coef=args.ent_coef, max_grad_norm=args.max_grad_norm, seed=args.seed,
                policy_kwargs={"normalize_images": False, "log_std_init": -2.0}, verbose=0)
    state = init_state(args.init)
    if state is not None:
        model.policy.load_state_dict({k: v.float() for k, v in state.items()})
    with torch.no_grad():
        model.policy.log_std.fill_(args.log_std)
    torch.set_num_threads(args.threads)
    return model


def actor_parameters(policy) -> list:
    """The actor's own parameters: its MLP, its action output and the log std."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]


def set_trainable(policy, args: Args, update: int) -> None:
    """Which parameters update number ``update`` (1-based) trains (``freeze_features``,
    ``critic_warmup``). A frozen parameter gets no gradient, so Adam leaves it (and its
    moments) untouched."""
    for param in policy.features_extractor.parameters():
        param.requires_grad_(not args.freeze_features)
    for param in actor_parameters(policy):
        param.requires_grad_(update > args.critic_warmup)


def validate(policy, args: Args) -> dict:
    """The deterministic policy's returns on validation tracks 50000+ (how the zoo tests it)."""
    victim = Victim(policy)
    victim.eval()
    seeds = list(range(dagger.VALIDATION_SEED, dagger.VALIDATION_SEED + args.val_episodes))
    returns = evaluate_victim(victim, seeds=seeds, n_envs=min(10, len(seeds)), env_id=args.env_id, progress=False)
    policy.train()
    return {"val_mean_return": round(float(np.mean(returns)), 2),
            "val_min_return": round(float(np.min(returns)), 2)}


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, description=__doc__.split("\n")[0])
    check_args(args)
    out = Path(args.out)
    command = "python -m roadside.baselines.train_rl_victim " + shlex.join(sys.argv[1:] if argv is None else argv)
    with dagger.logging_to(log, out.with_suffix(".log")):
        return _train(args, command, out)


def _train(args: Args, command: str, out: Path) -> int:
    log.info("command: %s", command)
    t0 = time.time()
    model = make_model(args)
    set_trainable(model.policy, args, 1)
    history: list[dict] = []
    best: dict = {"val_mean_return": -np.inf}

    def record(done: bool) -> dict:
        return {"command": command, "args": dataclasses.asdict(args), "wall_time_s": round(time.time() - t0, 1),
                "timesteps": int(model.num_timesteps), "finished": done,
                "first_train_track_seed": args.train_seed_offset, "history": history}

    class Progress(BaseCallback):
        """Logs each update's finished episodes; checkpoints every ``checkpoint_every`` updates."""

        def __init__(self):
            super().__init__()
            self.updates, self.returns = 0, []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
            return True

        def _on_rollout_end(self) -> None:  # before the update of this rollout
            self.updates += 1
            row = {"update": self.updates, "timesteps": int(self.num_timesteps),
                   "episodes": len(self.returns), "elapsed_s": round(time.time() - t0, 1)}
            if self.returns:
                row["mean_return"] = round(float(np.mean(self.returns)), 2)
            for key in ("train/value_loss", "train/approx_kl", "train/clip_fraction", "train/std"):
                if key in self.logger.name_to_value:
                    row[key.split("/")[1]] = float(self.logger.name_to_value[key])
            row["trained"] = "critic" if self.updates <= args.critic_warmup else "actor-critic"
            history.append(row)
            log.info("%s", json.dumps(row))
            set_trainable(model.policy, args, self.updates)
            self.returns = []
            if self.updates % args.checkpoint_every == 0:
                path = out.with_name(f"{out.stem}.update{self.updates}.pt")
                if args.val_episodes:  # the weights of updates 1 .. self.updates - 1
                    row.update(validate(model.policy, args), validated_updates=self.updates - 1)
                    log.info("validation after %d updates: %s", self.updates - 1, json.dumps(row))
                    if self.updates - 1 > args.critic_warmup and row["val_mean_return"] > best["val_mean_return"]:
                        best.update(row, path=str(path))  # only weights whose actor PPO has moved
                dagger.save_state_dict(model.policy, path)
                dagger.write_record(path, record(False))

    model.learn(total_timesteps=args.timesteps, callback=Progress(), progress_bar=False)
    selected = {}
    if args.val_episodes:
        updates = sum("update" in r for r in history)
        row = {**validate(model.policy, args), "validated_updates": updates}
        history.append(row)
        log.info("validation after %d updates: %s", updates, json.dumps(row))
        if row["val_mean_return"] > best["val_mean_return"]:
            best.update(row, path="final")
        selected["selected"] = {k: best[k] for k in ("validated_updates", "val_mean_return", "val_min_return", "path")}
        if best["path"] != "final":
            model.policy.load_state_dict(torch.load(best["path"], map_location="cpu", weights_only=True))
            log.info("keeping the weights after %d updates (best validation mean)", best["validated_updates"])
    dagger.save_state_dict(model.policy, out)
    dagger.write_record(out, {**record(True), **selected})  # the wall time includes the last validation
    log.info("wrote %s in %.0f s", out, time.time() - t0)
    return 0


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.baselines.train_rl_victim")
    sys.exit(main())
