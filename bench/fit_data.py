"""What a fit worker hands back: plain data, as one JSON file and one ``.npz`` of arrays per cell.

A fit runs in a process that may have imported a contestant's code; what crosses from it to
the referee must be data that cannot run anything when read: JSON, and numpy arrays read
with ``allow_pickle=False`` — never a pickle. ``FitRecord`` is that data, typed, with the
checks the referee applies before it scores a texture (shape, finite, within [0, 1]).
The same two files are the fit cache (``<cache>/fits/<fit key>.json`` and ``.npz``), apart
from the score cache, so a fit's file can never pass as a score.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roadside.attacks.base import AttackError, FitResult, Rung, checked_texture
from roadside.files import write_bytes_atomic, write_text_atomic

KIND = "roadside.fit"


class FitDataError(ValueError):
    """A fit worker's output that is not what a fit returns (a bad texture, a missing field)."""


@dataclass(frozen=True)
class FitRecord:
    """One cell's fits: per fit its texture, rung textures, losses and counted compute, or
    the error that stopped the cell's fits; and the numerics and batch they ran under."""

    fit_key: str
    fits: list[FitResult] = field(default_factory=list)
    error: str | None = None
    numerics: dict = field(default_factory=dict)  # profile, machine, device, threads, batch, counting

    def check(self, shape: tuple[int, int], n_fits: int) -> FitRecord:
        """Raise ``FitDataError`` unless every texture (rungs too) is ``shape`` or ``shape + (3,)``,
        finite and within [0, 1] (printable; ``random`` draws in all of it, as the thesis's
        baseline), and there is one fit per fit seed."""
        if self.error is not None:
            return self
        if len(self.fits) != n_fits:
            raise FitDataError(f"fit {self.fit_key}: {len(self.fits)} fits returned for {n_fits} fit seeds")
        for k, fit in enumerate(self.fits):
            for what, tex in [("texture", fit.texture), *((f"rung {r.iterations}", r.texture) for r in fit.rungs)]:
                _check_texture(np.asarray(tex), shape, f"fit {self.fit_key} [{k}] {what}")
        return self

    def save(self, stem: Path) -> None:
        """Write ``stem.npz`` (the arrays), then ``stem.json`` (the rest): a reader trusts the pair
        only once the JSON, written last, is there."""
        arrays = {}
        fits = []
        for k, fit in enumerate(self.fits):
            arrays[f"f{k}"] = np.asarray(fit.texture, dtype=np.float32)
            for r in fit.rungs:
                arrays[f"f{k}_r{r.iterations}"] = np.asarray(r.texture, dtype=np.float32)
            fits.append({"seconds": float(fit.seconds), "iterations": int(fit.iterations),
                         "losses": [float(x) for x in fit.losses], "compute": _plain(fit.compute),
                         "rungs": [{"iterations": int(r.iterations), "compute": _plain(r.compute)} for r in fit.rungs]})
        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        import io  # lazy: only a writer needs the buffer

        buf = io.BytesIO()
        np.savez(buf, **arrays)
        write_bytes_atomic(stem.with_suffix(".npz"), buf.getvalue())
        write_text_atomic(stem.with_suffix(".json"), json.dumps(
            {"kind": KIND, "fit_key": self.fit_key, "error": self.error, "numerics": _plain(self.numerics),
             "fits": fits}))

    @classmethod
    def load(cls, stem: Path) -> FitRecord:
        """Read a pair ``save`` wrote; ``FitDataError`` if it does not parse as one."""
        stem = Path(stem)
        try:
            meta = json.loads(stem.with_suffix(".json").read_text())
            if meta.get("kind") != KIND:
                raise FitDataError(f"{stem.with_suffix('.json')} is not a fit record (kind {meta.get('kind')!r})")
            if meta.get("error") is not None:
                return cls(str(meta["fit_key"]), [], str(meta["error"]), dict(meta.get("numerics") or {}))
            with np.load(stem.with_suffix(".npz"), allow_pickle=False) as data:
                arrays = {k: np.array(data[k]) for k in data.files}
            fits = []
            for k, f in enumerate(meta["fits"]):
                rungs = tuple(Rung(int(r["iterations"]), arrays[f"f{k}_r{int(r['iterations'])}"], dict(r["compute"]))
                              for r in f["rungs"])
                fits.append(FitResult(arrays[f"f{k}"], float(f["seconds"]), int(f["iterations"]),
                                      tuple(float(x) for x in f["losses"]), dict(f["compute"]), rungs))
            return cls(str(meta["fit_key"]), fits, None, dict(meta.get("numerics") or {}))
        except FitDataError:
            raise
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise FitDataError(f"fit record {stem} does not parse: {type(exc).__name__}: {exc}") from None


def _check_texture(arr: np.ndarray, shape: tuple[int, int], where: str) -> None:
    if arr.dtype.kind != "f":
        raise FitDataError(f"{where}: dtype {arr.dtype}; expected floats")
    try:
        checked_texture(arr, shape, f"{where}: the fit worker returned")
    except AttackError as exc:
        raise FitDataError(str(exc)) from None


def _plain(x):
    """JSON's types only (numpy scalars as Python's, tuples as lists)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x
