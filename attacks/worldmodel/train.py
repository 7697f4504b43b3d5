"""Train the world model f: collect data (Algorithm 1), fit the VAE, then the MDN-RNN.

    python -m roadside.attacks.worldmodel.train --family carracing --victim carracing-ppo-bc

Seeded, logged (stdout and ``<out>.log``), resumable (the dataset and each stage's weights
are kept beside the output; a rerun skips what exists). Writes the weights (a state_dict,
loaded with ``weights_only=True``), and an entry in ``index.json`` beside it with the sha256 and the quality
figures on held-out rollouts: one-step prediction error of f against the copy-the-last-
frame baseline, and the VAE's reconstruction error.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from roadside.attacks.worldmodel.collect import Dataset, collect
from roadside.attacks.worldmodel.models import WorldModel, WorldModelConfig, mdn_nll, vae_loss
from roadside.baselines import load_victim
from roadside.cli_args import flags_of, parse_dataclass
from roadside.envs.families import CARRACING
from roadside.envs.family import get_family
from roadside.envs.scenarios import get_scenario, list_scenarios
from roadside.envs.suites import get_suite
from roadside.files import sha256_of, torch_save_atomic, write_text_atomic

WEIGHTS_DIR = Path(__file__).with_name("weights")
INDEX = WEIGHTS_DIR / "index.json"


@dataclass
class Args:
    family: str = CARRACING.name
    """env family: the scenarios of this family provide the starts"""
    victim: str = "carracing-ppo-bc"
    """zoo name of the policy that is rolled out"""
    rollouts: int = 300
    """rollouts of the victim (thesis: 1000)"""
    length: int = 80
    """steps per rollout (thesis: 80)"""
    held_out: int = 24
    """rollouts kept aside for the quality figures"""
    vae_epochs: int = 6
    """VAE epochs over the frames"""
    rnn_epochs: int = 30
    """MDN-RNN epochs over the sequences"""
    vae_batch: int = 32
    """VAE batch size (thesis: 32)"""
    rnn_batch: int = 16
    """MDN-RNN batch size (thesis: 16)"""
    lr: float = 1e-3
    """Adam learning rate, both stages (thesis: 0.001)"""
    kl_weight: float = 1.0
    """weight of the VAE's KL term"""
    seed: int = 0
    """seeds data collection, initialisation and batching"""
    threads: int = 2
    """torch threads"""
    width: int = 8
    """VAE channels in its first layer (the attack's cost is mostly the decoder's: 8 is 4× cheaper than 16)"""
    residual_latent: bool = False
    """the MDN-RNN predicts z_{t+1} - z_t rather than z_{t+1} (WorldModelConfig.residual_latent)"""
    suite: str = ""
    """a suite whose instances give the starts (default: the family's hand-placed scenarios, or its first mined suite)"""
    out: str = ""
    """output weights file (default: weights/<family>.pt beside this module)"""


def starts_of(args: Args) -> list:
    """The scenarios whose window starts the rollouts begin at: the suite's instances, or the
    family's hand-placed scenarios; a family with none of those takes its first mined suite."""
    suite = args.suite
    if not suite:
        placed = [get_scenario(n) for n in list_scenarios() if get_scenario(n).family == args.family]
        if placed:
            return placed
        declared = list(get_family(args.family).mined_suites())
        if not declared:
            raise ValueError(f"family {args.family!r} has neither hand-placed scenarios nor mined suites to start from")
        suite = declared[0]
    info = get_suite(suite)
    if info.family != args.family:
        raise ValueError(f"suite {suite!r} is of family {info.family!r}, not {args.family!r}")
    return [get_scenario(n) for n in info.scenarios]


def command_of(args: Args) -> str:
    """The command that trains these weights again: the family, the victim and every flag set
    away from its default (not ``--out``, which names where this copy went)."""
    return shlex.join(["python", "-m", "roadside.attacks.worldmodel.train",
                       *flags_of(args, always=("family", "victim"), skip=("out",))])


def _parse() -> Args:
    return parse_dataclass(Args, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)


def train_vae(model: WorldModel, frames: np.ndarray, args: Args, log) -> None:
    g = torch.Generator().manual_seed(args.seed)
    opt = torch.optim.Adam(model.vae.parameters(), lr=args.lr)
    flat = frames.reshape(-1, 96, 96)
    for epoch in range(args.vae_epochs):
        order = torch.randperm(len(flat), generator=g).numpy()
        total = rec_total = 0.0
        for i in range(0, len(order), args.vae_batch):
            x = torch.from_numpy(flat[order[i: i + args.vae_batch]]).float()[:, None] / 255.0
            recon, mu, logvar = model.vae(x, generator=g)
            loss, rec, _ = vae_loss(recon, x, mu, logvar, args.kl_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(x)
            rec_total += float(rec.detach()) * len(x)
        log.info("vae epoch %d: loss %.2f, reconstruction %.2f per frame", epoch, total / len(flat), rec_total / len(flat))


@torch.no_grad()
def encode_all(model: WorldModel, frames: np.ndarray) -> torch.Tensor:
    r = frames.shape[0]
    out = []
    for i in range(r):
        x = torch.from_numpy(frames[i]).float()[:, None] / 255.0
        out.append(model.vae.encode(x)[0])
    return torch.stack(out)  # (R, L + 1, d)


def train_rnn(model: WorldModel, z: torch.Tensor, actions: np.ndarray, args: Args, log) -> None:
    g = torch.Generator().manual_seed(args.seed + 1)
    opt = torch.optim.Adam(model.rnn.parameters(), lr=args.lr)
    a = torch.from_numpy(actions)
    for epoch in range(args.rnn_epochs):
        order = torch.randperm(len(z), generator=g)
        total = 0.0
        for i in range(0, len(order), args.rnn_batch):
            idx = order[i: i + args.rnn_batch]
            logits, mean, log_std, _ = model.rnn(z[idx, :-1], a[idx])
            loss = mdn_nll(logits, mean, log_std, z[idx, 1:])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        log.info("mdn-rnn epoch %d: nll %.3f per latent dimension", epoch, total / len(z))


@torch.no_grad()
def quality(model: WorldModel, data: Dataset) -> dict:
    """Per-pixel mean squared errors on held-out rollouts (frames in [0, 1])."""
    f = torch.from_numpy(data.frames).float()[:, :, None] / 255.0  # (R, L + 1, 1, H, W)
    a = torch.from_numpy(data.actions)
    pred = torch.cat([model.predict(f[i: i + 1, :-1], a[i: i + 1]) for i in range(len(f))])
    target = f[:, 1:]
    one_step = float(((pred - target) ** 2).mean())
    copy_last = float(((f[:, :-1] - target) ** 2).mean())
    flat = f.flatten(0, 1)
    recon = torch.cat([model.vae.decode(model.vae.encode(flat[i: i + 256])[0]) for i in range(0, len(flat), 256)])
    return {
        "one_step_mse": one_step,
        "copy_last_frame_mse": copy_last,
        "vae_reconstruction_mse": float(((recon - flat) ** 2).mean()),
        "held_out_rollouts": int(len(f)),
    }


def main(args: Args | None = None) -> dict:
    args = args or _parse()
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    WEIGHTS_DIR.mkdir(parents=True, exist_ok=True)
    out = Path(args.out) if args.out else WEIGHTS_DIR / f"{args.family}.pt"
    work = out.with_suffix(".work")
    work.mkdir(parents=True, exist_ok=True)
    log = logging.getLogger("roadside.worldmodel.train")  # its own handlers: basicConfig is once per process
    log.setLevel(logging.INFO)
    log.propagate = False
    handlers = [logging.StreamHandler(), logging.FileHandler(work / "train.log")]
    for h in handlers:
        h.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
        log.addHandler(h)
    try:
        return _run(args, out, work, log)
    finally:
        for h in handlers:
            log.removeHandler(h)
            h.close()


def _run(args: Args, out: Path, work: Path, log: logging.Logger) -> dict:
    log.info("args %s", dataclasses.asdict(args))
    t0 = time.time()

    scenarios = starts_of(args)
    log.info("starts: %d scenarios (%s)", len(scenarios),
             args.suite or scenarios[0].suite or "the family's hand-placed scenarios")
    resumed = []
    data_path = work / "data.npz"
    if data_path.exists():
        resumed.append("data")
        data = Dataset.load(data_path)
        log.info("resumed: dataset %s", data.frames.shape)
    else:
        data = collect(scenarios, load_victim(args.victim), args.rollouts + args.held_out, args.length, args.seed)
        data.save(data_path)
        log.info("collected %s in %.0f s", data.frames.shape, time.time() - t0)
    train = Dataset(data.frames[: args.rollouts], data.actions[: args.rollouts], data.noise[: args.rollouts])
    held = Dataset(data.frames[args.rollouts:], data.actions[args.rollouts:], data.noise[args.rollouts:])

    model = WorldModel(WorldModelConfig(width=args.width, residual_latent=args.residual_latent))
    vae_path = work / "vae.pt"
    if vae_path.exists():
        resumed.append("vae")
        model.vae.load_state_dict(torch.load(vae_path, weights_only=True))
        log.info("resumed: VAE")
    else:
        train_vae(model, train.frames, args, log)
        torch_save_atomic(model.vae.state_dict(), vae_path)
    train_rnn(model, encode_all(model, train.frames), train.actions, args, log)
    model.eval()
    figures = quality(model, held)
    log.info("quality on held-out rollouts: %s", figures)
    if not figures["one_step_mse"] < figures["copy_last_frame_mse"]:
        log.warning("f does not beat the copy-the-last-frame baseline")
    torch_save_atomic({"config": model.cfg.to_dict(), "state_dict": model.state_dict()}, out)
    entry = {
        "family": args.family, "file": out.name, "sha256": sha256_of(out), "bytes": out.stat().st_size,
        "victim": args.victim, "args": dataclasses.asdict(args), "quality": figures,
        "train_seconds": round(time.time() - t0, 1),
        "resumed_stages": resumed,  # stages loaded from an earlier run: their time is not in train_seconds
        "command": command_of(args),
    }
    index_path = out.parent / INDEX.name  # the shipped index only for the shipped weights' folder
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    index[args.family] = entry
    write_text_atomic(index_path, json.dumps(index, indent=1) + "\n")
    log.info("wrote %s (%d bytes) in %.0f s", out, entry["bytes"], entry["train_seconds"])
    return entry


if __name__ == "__main__":
    from roadside.numerics import train_natively  # lazy: the script's start only

    train_natively("roadside.attacks.worldmodel.train")
    main()
