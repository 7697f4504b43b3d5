"""The victim zoo: shipped policy weights and their index (the victims' cards).

``baselines/zoo/index.json`` holds one entry per victim — name, env family and id, the
algorithm, the command that trained it, its return on the test seeds (mean, std, 95%
bootstrap CI) and its weight file's name, size and sha256. The checksum is checked
before a byte of the file reaches ``torch.load``; the load itself is ``weights_only``.

More zoos: every folder in ``$ROADSIDE_ZOO`` (``os.pathsep``-separated) holding an
``index.json`` of the same form adds its victims, so a new victim of a known architecture
is a weight file and an index entry, no code. Testing a victim and writing its card is
:mod:`roadside.baselines.evaluation`.
"""

from __future__ import annotations

import json
import os
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

from roadside.envs.family import get_family
from roadside.files import verified_path, write_text_atomic

if TYPE_CHECKING:  # torch and stable-baselines3 load in load_victim only: reading the cards (the
    from roadside.baselines.victim import Victim  # victims table, the ranking) must start fast

ZOO_DIR = Path(__file__).resolve().parent / "zoo"
INDEX_NAME = "index.json"
ZOO_PATH_VARIABLE = "ROADSIDE_ZOO"
TEST_SEEDS = tuple(range(100000, 100100))
DEFAULT_OBSERVATION = "roadside.envs.observation:FrameStacker"  # 4 grey 96 × 96 frames in [0, 1]  # never seen in training (it drives tracks 0, 1, 2, ...)

@dataclass(frozen=True)
class ReturnStats:
    """Episode returns summarised: mean, std (ddof 1), 95% bootstrap CI of the mean."""

    mean: float
    std: float
    ci95: tuple[float, float]
    episodes: int
    seeds: tuple[int, int]  # first and last seed


@dataclass(frozen=True)
class ZooEntry:
    """One shipped victim."""

    name: str
    family: str  # a registered env family
    env_id: str
    algorithm: str
    architecture: str
    training_command: str
    training_wall_time_s: float
    train_track_seeds: tuple[int, int]
    test_return: ReturnStats
    file: str
    size_bytes: int
    sha256: str
    # highway only: per road, {"finished": fraction of test episodes that reached the road
    # end, "episodes": n, "mean_return": m}; test_return then pools every road's episodes.
    test_per_road: dict | None = None
    data: str = ""  # what it was trained on, in words (episodes, tracks, objects)
    warm_start: str = ""  # the weights it started from ("": random initialisation)
    defence: str = ""  # how it was trained to resist the object ("": undefended)
    critic: dict | None = None  # the critic's fit to the discounted return on the test episodes
    stress_test: dict | None = None  # the family's stress test, if it has one (roadside.baselines.stress)
    observation: str = DEFAULT_OBSERVATION  # the frame pipeline it was trained on
    # what each training stage read besides its arguments, where it declared any (the defended
    # victims' texture pool: leaderboard texture file -> sha256, which change as entries do)
    training_inputs: list | None = None
    zoo_dir: str = ""  # the folder it was read from (not stored in the index)

    @classmethod
    def from_json(cls, d: dict) -> ZooEntry:
        d = dict(d)
        tr = dict(d["test_return"])
        tr["ci95"], tr["seeds"] = tuple(tr["ci95"]), tuple(tr["seeds"])
        d["test_return"] = ReturnStats(**tr)
        d["train_track_seeds"] = tuple(d["train_track_seeds"])
        return cls(**d)


# --------------------------------------------------------------------------- index
def zoo_dirs() -> list[Path]:
    """The shipped zoo, then every folder named in ``$ROADSIDE_ZOO``."""
    extra = [Path(p) for p in os.environ.get(ZOO_PATH_VARIABLE, "").split(os.pathsep) if p]
    return [ZOO_DIR, *extra]


class ZooIndexError(ValueError):
    """A zoo index that does not read as victims' cards; the message is one line naming the
    file, the victim and what it lacks, since a new victim is added by hand-editing an index."""


def _needed(cls) -> list[str]:
    """The fields of a card's dataclass that have no default (what every index entry must give)."""
    return [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING]


def _card(e, path: Path, i: int, zoo: Path) -> ZooEntry:
    """``victims[i]`` of the index at ``path`` as a card, or a ``ZooIndexError`` saying which
    field of which victim is missing or malformed."""
    if not isinstance(e, dict):
        raise ZooIndexError(f"zoo index {path}: victims[{i}] must be an object (a victim's card), "
                            f"got {type(e).__name__}")
    who = f"victim {e['name']!r}" if isinstance(e.get("name"), str) else f"victims[{i}] (it has no name)"
    missing = [k for k in _needed(ZooEntry) if k not in e]
    if missing:
        raise ZooIndexError(f"{who} in zoo index {path} lacks the field{'s' * (len(missing) > 1)} "
                            f"{', '.join(missing)}; a card needs {', '.join(_needed(ZooEntry))}")
    unknown = sorted(set(e) - {f.name for f in fields(ZooEntry)})
    if unknown:
        raise ZooIndexError(f"{who} in zoo index {path} has unknown field(s) {', '.join(unknown)}; "
                            f"known: {', '.join(f.name for f in fields(ZooEntry) if f.name != 'zoo_dir')}")
    stats = e["test_return"]
    lacks = [k for k in _needed(ReturnStats) if not isinstance(stats, dict) or k not in stats]
    if lacks:
        raise ZooIndexError(f"{who} in zoo index {path} lacks test_return.{', test_return.'.join(lacks)}; "
                            f"test_return needs {', '.join(_needed(ReturnStats))}")
    try:
        return ZooEntry.from_json({**e, "zoo_dir": str(zoo)})
    except (TypeError, ValueError) as exc:
        raise ZooIndexError(f"{who} in zoo index {path} is malformed ({type(exc).__name__}: {exc})") from None


def _read_one(zoo: Path) -> dict[str, ZooEntry]:
    path = Path(zoo) / INDEX_NAME
    if not path.is_file():
        return {}
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ZooIndexError(f"zoo index {path} is not valid JSON ({exc})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("victims"), list):
        raise ZooIndexError(f"zoo index {path} must be an object whose 'victims' is a list of victims' cards")
    cards = [_card(e, path, i, zoo) for i, e in enumerate(raw["victims"])]
    return {c.name: c for c in cards}


def read_index(zoo_dir: Path | None = None) -> dict[str, ZooEntry]:
    """Every victim's card, by name: of ``zoo_dir`` alone, or of all ``zoo_dirs()`` (a
    later folder's victim of the same name wins)."""
    entries: dict[str, ZooEntry] = {}
    for zoo in ([Path(zoo_dir)] if zoo_dir is not None else zoo_dirs()):
        entries.update(_read_one(zoo))
    return entries


def defended_victims(cards: dict[str, ZooEntry] | None = None) -> frozenset[str]:
    """The names of the victims whose card says ``defence`` (of ``cards``; default: every zoo's)."""
    cards = read_index() if cards is None else cards
    return frozenset(name for name, card in cards.items() if getattr(card, "defence", ""))


def write_index(entries: dict[str, ZooEntry], zoo_dir: Path | None = None) -> Path:
    """Write ``entries`` as ``zoo_dir``'s index (default: the shipped zoo), atomically."""
    path = Path(zoo_dir or ZOO_DIR) / INDEX_NAME
    optional = {"test_per_road", "critic", "data", "warm_start", "defence", "stress_test", "training_inputs"}
    victims = [{k: v for k, v in asdict(entries[name]).items()
                if k != "zoo_dir" and not (k in optional and not v)} for name in sorted(entries)]
    return write_text_atomic(path, json.dumps({"version": 1, "victims": victims}, indent=2) + "\n")


def list_victims(zoo_dir: Path | None = None, family: str | None = None) -> list[str]:
    """Names of the victims (of one env family, if given), sorted."""
    return sorted(n for n, e in read_index(zoo_dir).items() if family is None or e.family == family)


def get_entry(name: str, zoo_dir: Path | None = None) -> ZooEntry:
    """The index entry of ``name``; ``KeyError`` listing the known names otherwise."""
    entries = read_index(zoo_dir)
    if name not in entries:
        known = ", ".join(sorted(entries)) or "(none)"
        raise KeyError(f"unknown victim {name!r}; known victims: {known}")
    return entries[name]


def load_victim(name: str, zoo_dir: Path | None = None) -> Victim:
    """The victim ``name`` as a :class:`Victim` in eval mode, after checking its sha256.

    Raises ``KeyError`` for an unknown name and ``ValueError`` (a ``ChecksumError``, its
    message containing "checksum" and the file's path) when the file is missing or
    differs from the index.
    """
    import torch  # lazy: only loading weights needs torch (see the imports)

    from roadside.baselines.victim import Victim

    entry = get_entry(name, zoo_dir)
    check_observation(entry)
    path = verified_path(Path(entry.zoo_dir) / entry.file, entry.sha256, f"victim {name!r}")
    state = torch.load(path, map_location="cpu", weights_only=True)
    check_input_channels(entry, state)
    return Victim.from_state_dict(state)


def _reference(obj) -> str:
    return obj if isinstance(obj, str) else f"{obj.__module__}:{obj.__qualname__}"


def check_observation(entry: ZooEntry) -> None:
    """Refuse a victim whose frame pipeline is not its family's (``ValueError`` naming both)."""
    family = get_family(entry.family)  # KeyError listing the families
    if _reference(family.observation) != entry.observation:
        raise ValueError(f"victim {entry.name!r} was trained on the observation pipeline {entry.observation!r}, "
                         f"but family {entry.family!r} observes through {_reference(family.observation)!r}; "
                         "a victim runs only on the pipeline it was trained on")


def check_input_channels(entry: ZooEntry, state: dict) -> None:
    """Refuse weights whose first layer does not take the family's stack of frames."""
    stack = getattr(get_family(entry.family).make_stacker(), "stack", None)
    convs = [v for k, v in state.items() if k.startswith("features_extractor.") and v.ndim == 4]
    if not convs:
        raise ValueError(f"victim {entry.name!r}: its weights have no convolution under 'features_extractor.'; "
                         "expected an SB3 ActorCriticCnnPolicy state dict")
    if stack is not None and convs[0].shape[1] != stack:
        raise ValueError(f"victim {entry.name!r} takes {convs[0].shape[1]} input channels but family "
                         f"{entry.family!r} stacks {stack} frames")
