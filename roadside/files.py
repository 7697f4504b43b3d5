"""Files that are never half-written, and files checked before they are trusted.

The one copy of the mechanisms every folder needs: an atomic write (a temporary file
beside the target, renamed into place), checksum-then-load (a file's sha256 is checked
against an index before a byte of it reaches a loader) and an exclusive lock for a
read-merge-write that two processes may run at once. It imports nothing of ``roadside``,
so every folder (``envs`` included) may use it without breaking the layering.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class ChecksumError(ValueError):
    """A file that differs from the checksum its index records (or is missing)."""


class MissingFileError(ChecksumError, FileNotFoundError):
    """A file its index names is not there (so its checksum cannot be checked)."""


@contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[str]:
    """A temporary file beside ``path`` to write to (by name, so any writer — cv2, torch.save
    — can); renamed into place when the block succeeds, removed when it raises."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


@contextmanager
def locked(folder: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (created if absent) for the block; another
    process's ``locked`` on it waits until the block ends. An atomic write keeps a file whole,
    not a merge: two processes that each read a file of the folder, add to it and write it back
    leave only one's additions. The folder is locked through its own descriptor, so no lock
    file is left among reviewed files, and the lock ends with the process however it ends
    (``flock``), so a killed run leaves nothing to clean up. Not re-entrant: a second
    ``locked`` on the same folder inside the block, in the same process, waits forever."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield folder
    finally:
        os.close(fd)  # closing the descriptor releases its lock


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically: readers see the old content or the new."""
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        fh.write(text)
    return Path(path)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def torch_save_atomic(obj, path: str | Path) -> Path:
    """``torch.save`` ``obj`` to ``path`` atomically and byte-reproducibly: through a file
    object, since ``torch.save`` given a file name writes that (temporary) name into the
    archive."""
    import torch  # lazy: the core modules import no torch (the command line's start-up)

    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        torch.save(obj, fh)
    return Path(path)


def copy_atomic(source: str | Path, dest: str | Path) -> Path:
    """Copy ``source`` to ``dest`` atomically (a reader never sees a partial copy)."""
    with atomic_path(dest, suffix=Path(dest).suffix + ".tmp") as tmp:
        shutil.copyfile(source, tmp)
    return Path(dest)


def sha256_of(path: str | Path) -> str:
    """The file's sha256, hex, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verified_path(path: str | Path, expected_sha256: str, what: str) -> Path:
    """``path`` once its sha256 equals ``expected_sha256``; ``ChecksumError`` naming ``what``
    (e.g. "victim 'carracing-ppo-bc'"), the file and both digests otherwise."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"checksum check failed for {what}: file {path} is missing")
    digest = sha256_of(path)
    if digest != expected_sha256:
        raise ChecksumError(
            f"checksum mismatch for {what}: {path} has sha256 {digest}, its index expects {expected_sha256}"
        )
    return path
