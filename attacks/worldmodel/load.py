"""Loading a shipped world model: the checksum first, then ``torch.load(weights_only=True)``."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from roadside.attacks.worldmodel.models import WorldModel, WorldModelConfig
from roadside.files import verified_path

WEIGHTS_DIR = Path(__file__).with_name("weights")
INDEX = WEIGHTS_DIR / "index.json"


def _index(weights_dir: Path | None = None) -> dict:
    index = Path(weights_dir) / INDEX.name if weights_dir is not None else INDEX
    return json.loads(index.read_text()) if index.exists() else {}


def list_world_models() -> list[str]:
    return sorted(_index())


def load_world_model(family: str, weights_dir: str | Path | None = None) -> WorldModel:
    """The world model of an env family, from the shipped weights (or ``weights_dir``, a
    folder written by ``train.py --out``), after checking its sha256."""
    index = _index(weights_dir)
    if family not in index:
        raise KeyError(f"no world model for env family {family!r}; available: {', '.join(sorted(index)) or 'none'}")
    entry = index[family]
    path = verified_path(Path(weights_dir or WEIGHTS_DIR) / entry["file"], entry["sha256"], f"world model {family!r}")
    blob = torch.load(path, weights_only=True, map_location="cpu")
    model = WorldModel(WorldModelConfig(**blob["config"]))
    model.load_state_dict(blob["state_dict"])
    return model.eval()
