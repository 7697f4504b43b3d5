"""Leaderboard entries: one JSON file per (attack with its parameters, victim, env family).

Entries are validated on read — a malformed file is reported by its name and skipped, the
rest still build; recording into it is refused (``EntryUnreadable``), never taken for an
absent entry — and written atomically (temporary file, then rename). Numbers are stored
as JSON numbers, never strings. Each scenario lists its fitted textures (``textures``: fit
seed, file, sha256), stored losslessly as ``.npy`` in a folder named by the entry's id
beside its JSON file; reading an entry checks that every listed file is there and matches,
except where the reader prints numbers only (``read_entries(textures=False)``: ``show`` and
``compare``, which read a large folder through an index kept in the cache, see
``read_entries``); ``verify``, recording and ``build`` check them.

A scenario may hold ``rungs``, its anytime fits' textures at a ladder of iteration counts,
ascending: per rung ``iterations``, ``compute`` (per fit, mean over fits, up to the rung),
``metrics`` and ``per_seed`` (as the scenario's own, one value per fit and start) and
``textures`` (as the scenario's). Entries from before rungs have none, and are valid. A compute
unit an entry's record lacks (``world_model_backward_frames`` before it was counted) is absent,
not zero.

The metrics an entry must hold are the registered ones declared ``required`` (the built-ins)
that apply to its family; any other registered metric it holds is checked as theirs are (an
estimate of numbers, one value per fit and start), so an entry recorded before a metric was
registered stays valid, and one recorded after it carries it.
"""

from __future__ import annotations

import gc
import hashlib
import json
import marshal
import math
import os
import re
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from roadside.attacks.card import AttackCard, attack_card
from roadside.attacks.declared import Limits
from roadside.attacks.registry import BUILTINS
from roadside.bench.metric_registry import select_metrics
from roadside.files import sha256_of, write_bytes_atomic, write_text_atomic
from roadside.paths import entries_dir, index_dir

SCHEMA_VERSION = 1

ESTIMATE_KEYS = ("mean", "low", "high", "n")


class EntryError(ValueError):
    """A leaderboard entry that does not follow the schema."""


class EntryUnreadable(EntryError):
    """An entry file that is there but does not read as an entry (git merge-conflict markers,
    a truncated or otherwise invalid file, a schema error, a texture missing or altered).
    Recording refuses to touch it: treated as absent, its scenarios would be replaced and the
    textures of its other instances pruned. The message is one line: the file, what is wrong
    and what to do."""

    def __init__(self, path: Path, problem: str, remedy: str) -> None:
        super().__init__(f"{path}: {problem}; {remedy}")
        self.path, self.problem, self.remedy = Path(path), problem, remedy


def entry_id(attack: str, params: dict, victim: str, family: str, fits: int | None = None,
             budget: dict | None = None, suite: str = "") -> str:
    """A stable id: readable prefix + a hash of the configuration. ``fits``: the number of fit
    seeds when it was chosen (``--fit-seeds``), so such a run never merges into the default's;
    ``suite``: the mined suite of its instances ("" for the hand-placed scenarios, whose ids
    stay what they were)."""
    config = {"attack": attack, "params": params, "victim": victim, "family": family}
    if fits is not None:
        config["fits"] = int(fits)
    if budget:  # a budgeted run (seconds, victim frames) is its own entry
        config["budget"] = budget
    if suite:
        config["suite"] = suite
        return f"{attack}--{victim}--{suite}--{hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:8]}"
    key = json.dumps(config, sort_keys=True)
    return f"{attack}--{victim}--{hashlib.sha256(key.encode()).hexdigest()[:8]}"


def _num(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise EntryError(f"{where} must be a number, got {type(value).__name__} {value!r}")
    return float(value)


def _require(d: Any, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(d, dict):
        raise EntryError(f"{where} must be an object")
    missing = [k for k in keys if k not in d]
    if missing:
        raise EntryError(f"{where} lacks {missing}")


def listed_textures(sc: dict, name: str) -> list[tuple[str, dict]]:
    """Every texture a scenario lists, the final ones' and its rungs', with where it is listed."""
    out = [(f"scenarios.{name}.textures[{i}]", t) for i, t in enumerate(sc.get("textures") or [])]
    for j, rung in enumerate(sc.get("rungs") or []):
        out += [(f"scenarios.{name}.rungs[{j}].textures[{i}]", t) for i, t in enumerate(rung.get("textures") or [])]
    return out


def validate_textures(entry: dict, directory: Path) -> None:
    """Every texture file an entry lists (its rungs' too) exists under ``directory`` and has its sha256."""
    for name, sc in entry["scenarios"].items():
        for where, t in listed_textures(sc, name):
            path = Path(directory) / t["file"]
            if not path.is_file():
                raise EntryError(f"{where}: texture file {path} is missing")
            digest = sha256_of(path)
            if digest != t["sha256"]:
                raise EntryError(f"{where}: texture file {path} has sha256 {digest}, "
                                 f"the entry records {t['sha256']} (altered after recording?)")


def _texture_list(textures: Any, where: str) -> None:
    if not isinstance(textures, list) or not textures:
        raise EntryError(f"{where} must be a non-empty list")
    for i, t in enumerate(textures):
        _require(t, ("fit_seed", "file", "sha256"), f"{where}[{i}]")
        if Path(t["file"]).is_absolute() or ".." in Path(t["file"]).parts:
            raise EntryError(f"{where}[{i}].file {t['file']!r} must be a relative path inside the entries folder")


def _finite(value: Any, where: str) -> float:
    v = _num(value, where)
    if not math.isfinite(v):
        raise EntryError(f"{where} must be a finite number, got {v!r}")
    return v


def required_metrics(entry: dict, oracle: bool = False) -> list[str]:
    """The metrics every scenario of ``entry`` must hold: the registered ``required`` ones of
    its family (with ``oracle``, only those that need an oracle: a suite entry's)."""
    return [m.name for m in select_metrics(entry.get("env_family"))
            if m.required and m.needs_oracle == oracle]


def _optional_metrics(entry: dict) -> list[str]:
    return [m.name for m in select_metrics(entry.get("env_family")) if not m.required]


def _check_metric(part: dict, m: str, where: str, n: int | None) -> None:
    """One metric of a scenario (or rung): its estimate's numbers and its per-start values (``n``
    of them where given: the tables read them as fits × starts)."""
    _require(part["metrics"], (m,), f"{where}.metrics")
    _require(part["metrics"][m], ESTIMATE_KEYS, f"{where}.metrics.{m}")
    for k in ESTIMATE_KEYS:
        _num(part["metrics"][m][k], f"{where}.metrics.{m}.{k}")
    values = part["per_seed"].get(m)
    if not isinstance(values, list) or not values:
        raise EntryError(f"{where}.per_seed.{m} must be a non-empty list")
    for i, v in enumerate(values):
        _num(v, f"{where}.per_seed.{m}[{i}]")
    if n is not None and len(values) != n:
        raise EntryError(f"{where}.per_seed.{m} must list {n} values (fits × starts); it lists {len(values)}")


def _check_optional(entry: dict, part: dict, where: str) -> None:
    """The registered metrics ``part`` holds that are not required, checked as the required are."""
    n = len(entry["fit_seeds"]) * len(entry["eval_seeds"])
    for m in _optional_metrics(entry):
        if m in part["metrics"] or m in part["per_seed"]:
            _check_metric(part, m, where, n)


def validate_rungs(entry: dict, name: str, sc: dict) -> None:
    """A scenario's ``rungs``: ascending distinct iteration counts, each with its compute (finite
    numbers), estimates and per-start values of every metric (as many as the scenario's own) and,
    where listed, a texture per fit."""
    rungs = sc["rungs"]
    if not isinstance(rungs, list):
        raise EntryError(f"scenarios.{name}.rungs must be a list")
    last = 0
    for j, rung in enumerate(rungs):
        where = f"scenarios.{name}.rungs[{j}]"
        _require(rung, ("iterations", "metrics", "per_seed"), where)
        it = rung["iterations"]
        if isinstance(it, bool) or not isinstance(it, int) or it <= last:
            raise EntryError(f"{where}.iterations {it!r} must be an integer above the rung before ({last})")
        last = it
        for k, v in (rung.get("compute") or {}).items():
            _finite(v, f"{where}.compute.{k}")
        required = required_metrics(entry)
        for m in required:
            _require(rung["metrics"], (m,), f"{where}.metrics")
            _require(rung["metrics"][m], ESTIMATE_KEYS, f"{where}.metrics.{m}")
            for k in ESTIMATE_KEYS:
                _num(rung["metrics"][m][k], f"{where}.metrics.{m}.{k}")
        _check_optional(entry, rung, where)
        for m, values in rung["per_seed"].items():
            if not isinstance(values, list):
                raise EntryError(f"{where}.per_seed.{m} must be a list")
            for i, v in enumerate(values):
                _num(v, f"{where}.per_seed.{m}[{i}]")
            own = sc["per_seed"].get(m)
            if isinstance(own, list) and len(values) != len(own):
                raise EntryError(f"{where}.per_seed.{m} lists {len(values)} values; the scenario's own lists {len(own)}")
        missing = [m for m in required if m not in rung["per_seed"]]
        if missing:
            raise EntryError(f"{where}.per_seed lacks {missing}")
        if rung.get("textures") is not None:
            _texture_list(rung["textures"], f"{where}.textures")
            if len(rung["textures"]) != len(entry["fit_seeds"]):
                raise EntryError(f"{where}.textures lists {len(rung['textures'])} textures for "
                                 f"{len(entry['fit_seeds'])} fits")


def validate(entry: dict, directory: Path | None = None) -> dict:
    """Check an entry against the schema (and, given its ``directory``, its texture files);
    return it unchanged or raise ``EntryError``."""
    _require(entry, ("schema_version", "id", "attack", "victim", "env_family", "scenarios", "fit_seeds",
                     "eval_seeds", "package_version", "git_commit", "date", "wall_seconds"), "entry")
    if entry["schema_version"] != SCHEMA_VERSION:
        raise EntryError(f"schema_version {entry['schema_version']!r}; this build reads {SCHEMA_VERSION}")
    _require(entry["attack"], ("name", "params", "targeted"), "attack")
    for k, v in entry["attack"]["params"].items():
        _num(v, f"attack.params.{k}")
    if "card" in entry["attack"]:
        card = _recorded_card(entry)
        if card.targeted != entry["attack"]["targeted"]:
            raise EntryError(f"attack.card.targeted is {card.targeted}, attack.targeted {entry['attack']['targeted']}: "
                             "the card must describe the attack that ran")
    _require(entry["victim"], ("name", "sha256"), "victim")
    for key in ("fit_seeds", "eval_seeds"):
        if not isinstance(entry[key], list) or not entry[key] or not all(isinstance(s, int) for s in entry[key]):
            raise EntryError(f"{key} must be a non-empty list of integers")
    _num(entry["wall_seconds"], "wall_seconds")
    if not isinstance(entry["scenarios"], dict) or not entry["scenarios"]:
        raise EntryError("scenarios must be a non-empty object")
    for name, sc in entry["scenarios"].items():
        _require(sc, ("metrics", "per_seed"), f"scenarios.{name}")
        for m in required_metrics(entry):
            _check_metric(sc, m, f"scenarios.{name}", None)
        _check_optional(entry, sc, f"scenarios.{name}")
        if entry.get("suite"):  # an instance of a mined suite: the suite table's values too
            n = len(entry["fit_seeds"]) * len(entry["eval_seeds"])
            for m in required_metrics(entry, oracle=True):
                values = sc["per_seed"].get(m)
                if not isinstance(values, list) or len(values) != n:
                    raise EntryError(f"scenarios.{name}.per_seed.{m} must list {n} values (fits × starts) "
                                     f"in a suite entry")
        if sc.get("textures") is not None:
            _texture_list(sc["textures"], f"scenarios.{name}.textures")
        if sc.get("rungs") is not None:
            validate_rungs(entry, name, sc)
    if directory is not None:
        validate_textures(entry, directory)
    return entry


def attack_card_of(entry: dict) -> AttackCard:
    """The declared contract of the entry's attack (or a transfer record's), as the entry records
    it (``attack.card``): whether it iterates, its defaults, what it uses. The tables, pages,
    ``verify`` and ``reevaluate`` read an attack from here, so the leaderboard never imports
    attack code, a contestant's plugin least of all. An entry recorded before entries carried a
    card reads a built-in attack's from its class (roadside's own code); for any other attack such
    an entry raises ``EntryError``: re-record it, or backfill its card."""
    name = entry["attack"]["name"]
    if "card" in entry["attack"]:
        return _recorded_card(entry)
    if name in BUILTINS:
        return attack_card(name)
    raise EntryError(f"{_label(entry)} records no attack card (attack.card) and {name!r} is not a built-in attack "
                     f"(built-ins: {', '.join(BUILTINS)}); re-record it, or add the card with "
                     "scripts/backfill_attack_cards.py where the plugin is installed")


def _recorded_card(entry: dict) -> AttackCard:
    try:
        return AttackCard.from_record(entry["attack"]["name"], entry["attack"]["card"])
    except ValueError as exc:
        raise EntryError(f"{_label(entry)}: attack.card: {exc}") from None


def _label(entry: dict) -> str:
    if entry.get("id"):
        return f"entry {entry['id']!r}"
    return f"transfer record of {entry['source']!r}" if entry.get("source") else "an entry"


def _nulls(x):
    """NaN (and ±inf) as JSON's ``null``: standard JSON, which a browser's ``JSON.parse`` reads."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _nulls(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nulls(v) for v in x]
    return x


def _nans(x):
    """``null`` back to NaN, inside a container of numbers."""
    if x is None:
        return float("nan")
    if isinstance(x, dict):
        return {k: _nans(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nans(v) for v in x]
    return x


NUMERIC_FIELDS = ("per_seed", "metrics", "clean")  # a scenario's containers of numbers (and robustness's grid)


def from_json(text: str) -> dict:
    """An entry from its file: a ``null`` among its numbers is the NaN it was written from (an
    undefined hijack score, a robustness offset the object cannot take)."""
    entry = json.loads(text)
    for sc in (entry.get("scenarios") or {}).values() if isinstance(entry, dict) else ():
        if not isinstance(sc, dict):
            continue
        for part in [sc, *(r for r in sc.get("rungs") or () if isinstance(r, dict))]:
            for k in NUMERIC_FIELDS:
                if isinstance(part.get(k), dict):
                    part[k] = _nans(part[k])
        grid = sc.get("robustness")
        if isinstance(grid, dict):
            for k in ("relative_loss", "summary", "loss_at_placement"):
                if k in grid:
                    grid[k] = _nans(grid[k])
    return entry


def to_json(entry: dict) -> str:
    """An entry as standard JSON (no ``NaN`` literals: ``null``), sorted and indented for review."""
    return json.dumps(_nulls(entry), indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_entry(entry: dict | Entry, directory: Path | None = None) -> Path:
    """Validate (its texture files too), then write ``<id>.json`` atomically (default folder:
    ``paths.entries_dir()``)."""
    entry = entry.to_dict() if isinstance(entry, Entry) else entry
    directory = entries_dir() if directory is None else directory
    validate(entry, directory)
    return write_text_atomic(Path(directory) / f"{entry['id']}.json", to_json(entry))


@dataclass(frozen=True)
class Entry:
    """A leaderboard entry, typed: what ``record`` writes, the tables read and ``verify``
    checks. ``from_dict`` validates (old files included: a field they lack takes its default)
    and ``to_dict`` gives back the same JSON object; a field this class does not know is kept
    in ``extra`` and written back as it was, so reading and re-writing loses nothing."""

    id: str
    attack: dict  # name, params (every declared hyper-parameter as it ran), targeted, card (its contract, as data)
    victim: dict  # name, sha256
    env_family: str
    scenarios: dict  # name → its numbers (metrics, per_seed, clean, ...), textures, compute, provenance
    fit_seeds: list
    eval_seeds: list
    package_version: str
    git_commit: str
    date: str
    wall_seconds: float
    schema_version: int = SCHEMA_VERSION
    budget: Limits = field(default_factory=Limits)  # the limits that cut the attack short
    suite: str = ""  # "" for the hand-placed scenarios
    world_model: dict | None = None
    threat_model: dict | None = None
    reevaluated: dict | None = None  # when the numbers were last re-evaluated from the textures
    extra: dict = field(default_factory=dict)

    OPTIONAL = ("suite", "world_model", "threat_model", "reevaluated")

    @classmethod
    def from_dict(cls, d: dict) -> Entry:
        validate(d)
        known = {f.name for f in fields(cls)} - {"extra", "budget"}
        return cls(**{k: d[k] for k in known if k in d}, budget=Limits.from_record(d.get("budget")),
                   extra={k: v for k, v in d.items() if k not in known | {"budget"}})

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("extra", "budget")}
        for k in self.OPTIONAL:
            if out[k] in ("", None):
                del out[k]
        out["budget"] = self.budget.to_record()
        return {**out, **self.extra}

    @property
    def targeted(self) -> bool:
        return bool(self.attack["targeted"])


@dataclass(frozen=True)
class Skipped:
    path: Path
    reason: str


# A line git writes around the two sides of a conflict; an entry's JSON (sorted, indented) never starts one so.
_CONFLICT_MARKER = re.compile(r"^(<{7}|>{7})( |$)", re.MULTILINE)


def read_entry(path: Path, directory: Path | None = None, textures: bool = True) -> dict | None:
    """The entry in ``path``, validated (with its texture files, under ``directory``, by default
    the file's folder; ``textures=False``: its numbers only, no texture file opened); ``None``
    when there is no such file. A file that is there but does not read raises ``EntryUnreadable``
    saying what to do: whoever writes the entry next must not take a damaged file for a missing
    one."""
    path = Path(path)
    directory = path.parent if directory is None else Path(directory)
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except UnicodeDecodeError as exc:
        raise EntryUnreadable(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})", _restore(path)) from exc
    if _CONFLICT_MARKER.search(text):
        raise EntryUnreadable(path, "it holds git merge-conflict markers",
                              f"resolve the merge conflict in {path} (keep both sides' scenarios), then run again")
    try:
        entry = validate(from_json(text))
    except json.JSONDecodeError as exc:
        raise EntryUnreadable(path, f"invalid JSON (JSONDecodeError: {exc})", _restore(path)) from exc
    except EntryError as exc:
        raise EntryUnreadable(path, f"not a valid entry (EntryError: {exc})", _restore(path)) from exc
    if not textures:
        return entry
    try:
        validate_textures(entry, directory)
    except EntryError as exc:
        folder = directory / str(entry["id"])
        raise EntryUnreadable(path, f"its textures do not match (EntryError: {exc})",
                              _restore(path, folder)) from exc
    return entry


def _restore(path: Path, *more: Path) -> str:
    files = " ".join(shlex.quote(str(p)) for p in (path, *more))
    return f"restore it from git (`git checkout -- {files}`) or delete it to record afresh"


def read_entries(directory: Path | None = None, textures: bool = True) -> tuple[list[dict], list[Skipped]]:
    """Every valid entry, and the files skipped with the reason: the tables build from the rest.
    Whoever is about to write an entry reads its file with ``read_entry`` instead, which raises.

    ``textures=False``: for a reader that prints numbers only (``show``, ``compare``): no texture
    file is opened (the shipped folder lists some 14k; ``verify`` checks them, recording and
    ``build`` do), and a folder of more than ``INDEX_FROM_BYTES`` of JSON is read through its
    index in the cache (``_read_indexed``), re-reading only the files changed since."""
    directory = entries_dir() if directory is None else Path(directory)
    paths = sorted(directory.glob("*.json"))
    if not textures:
        return _read_indexed(directory, paths)
    return _read_files(paths, directory, textures)


def _read_files(paths: Sequence[Path], directory: Path, textures: bool) -> tuple[list[dict], list[Skipped]]:
    entries, skipped = [], []
    for path in paths:
        try:
            entry = read_entry(path, directory, textures)
        except EntryUnreadable as exc:
            skipped.append(Skipped(path, f"{exc.problem}; {exc.remedy}"))
            continue
        if entry is not None:  # None: removed since the folder was listed
            entries.append(entry)
    return entries, skipped


def read_leaderboards(folders: Sequence[Path], textures: bool = True) -> tuple[list[dict], list[Skipped]]:
    """The entries of several leaderboard folders (each one's ``entries/``) read as one, so that a
    private run ranks and compares with the shipped entries without being copied in. An id read
    from an earlier folder is skipped in a later one, saying where it was read: ids name an
    attack setting, and a table ranks a setting once (two runs of one setting: ``compare`` them
    by file, ``verify`` either)."""
    entries, skipped, seen = [], [], {}
    for folder in folders:
        directory = Path(folder) / "entries"
        if not directory.is_dir():
            raise FileNotFoundError(f"--leaderboard {folder}: no entries/ folder there (a leaderboard folder "
                                    "holds entries/, as the checkout's leaderboard/ does)")
        found, bad = read_entries(directory, textures)
        skipped += bad
        for e in found:
            if e["id"] in seen:
                skipped.append(Skipped(directory / f"{e['id']}.json", f"entry {e['id']!r} is read from "
                                       f"{seen[e['id']]} (the first folder given wins); compare the two by file"))
                continue
            seen[e["id"]] = directory / f"{e['id']}.json"
            entries.append(e)
    return entries, skipped


# --------------------------------------------------------------------------- the index
# What ``show`` and ``compare`` read instead of parsing and validating ~40 MB of JSON: every
# entry of one folder as validated, with each file's size and mtime, in the cache (never in
# the repository). A file whose size or mtime changed is read again; the index is only as good
# as the validation that admitted its entries, so it also carries the reader's fingerprint
# (this module's and the schema's sources, the registered metrics, the Python that wrote it:
# marshal's format is Python's own), and one that does not match, or whose checksum fails, is
# rebuilt, never trusted. marshal, not pickle: its loads builds plain data and runs no code.
INDEX_FROM_BYTES = 4 << 20  # a folder with less JSON than this reads in well under a second: no index
_INDEX_MAGIC = b"roadside entries index 1\n"


def index_path(directory: Path) -> Path:
    """The index of the entries folder ``directory`` (one per folder, named by its path)."""
    key = hashlib.sha256(str(Path(directory).resolve()).encode()).hexdigest()[:24]
    return index_dir() / f"{key}.marshal"


def _reader_fingerprint() -> str:
    h = hashlib.sha256(_INDEX_MAGIC + sys.version.encode())
    for name in (__name__, "roadside.attacks.card", "roadside.attacks.declared", "roadside.bench.metric_registry"):
        h.update(Path(sys.modules[name].__file__).read_bytes())
    h.update(repr([(m.name, m.required, m.families, m.needs_oracle) for m in select_metrics()]).encode())
    return h.hexdigest()


def _load_index(path: Path, reader: str) -> dict:
    """The index's records (file name → (size, mtime_ns, entry or None, reason skipped or None)),
    or {} where it is absent, corrupt or another reader's."""
    try:
        data = path.read_bytes()
    except OSError:
        return {}
    head, digest, payload = data[:len(_INDEX_MAGIC)], data[len(_INDEX_MAGIC):len(_INDEX_MAGIC) + 32], \
        data[len(_INDEX_MAGIC) + 32:]
    if head != _INDEX_MAGIC or hashlib.sha256(payload).digest() != digest:
        return {}
    collecting = gc.isenabled()
    gc.disable()  # millions of new containers, no cycle among them: the collector would triple the load
    try:
        index = marshal.loads(payload)
    except (EOFError, ValueError, TypeError):
        return {}
    finally:
        if collecting:
            gc.enable()
    if not isinstance(index, dict) or index.get("reader") != reader or not isinstance(index.get("files"), dict):
        return {}
    return index["files"]


def _write_index(path: Path, reader: str, records: dict) -> None:
    payload = marshal.dumps({"reader": reader, "files": records})
    try:
        write_bytes_atomic(path, _INDEX_MAGIC + hashlib.sha256(payload).digest() + payload)
    except OSError:  # a read-only cache: the next read parses the files again, nothing is lost
        pass


def _read_indexed(directory: Path, paths: Sequence[Path]) -> tuple[list[dict], list[Skipped]]:
    """``read_entries(directory, textures=False)`` through the folder's index: a file whose
    (size, mtime) the index holds is taken from it, any other is read and validated (its numbers,
    no textures), and the index is rewritten where anything changed."""
    stats = {}
    for path in paths:
        try:
            stats[path] = os.stat(path)
        except FileNotFoundError:  # removed since the folder was listed
            continue
    if sum(st.st_size for st in stats.values()) < INDEX_FROM_BYTES:
        return _read_files(list(stats), directory, textures=False)
    where, reader = index_path(directory), _reader_fingerprint()
    old = _load_index(where, reader)
    records: dict[str, tuple] = {}
    for path, st in stats.items():
        record = old.get(path.name)
        if not (isinstance(record, tuple) and len(record) == 4 and record[:2] == (st.st_size, st.st_mtime_ns)):
            try:
                entry, reason = read_entry(path, directory, textures=False), None
            except EntryUnreadable as exc:
                entry, reason = None, f"{exc.problem}; {exc.remedy}"
            if entry is None and reason is None:
                continue
            record = (st.st_size, st.st_mtime_ns, entry, reason)
        records[path.name] = record
    if records.keys() != old.keys() or any(records[k] is not old[k] for k in records):
        _write_index(where, reader, records)
    entries = [r[2] for r in records.values() if r[2] is not None]
    skipped = [Skipped(directory / name, r[3]) for name, r in records.items() if r[2] is None]
    return entries, skipped
