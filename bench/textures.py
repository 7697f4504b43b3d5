"""Textures as files: lossless ``.npy`` (what entries store) or 16-bit PNG, checked on load.

A texture is the object's image, ``(rows, cols)`` grey or ``(rows, cols, 3)`` RGB, float in
[0, 1]. Files are written atomically; a file of the wrong shape, dtype or range, or with
NaN, is refused with what was expected.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np

from roadside.files import write_bytes_atomic


def check_texture(arr, shape: tuple[int, int], where: str = "texture") -> np.ndarray:
    """``arr`` as float32 once it is ``shape`` or ``shape + (3,)``, finite and in [0, 1]."""
    arr = np.asarray(arr)
    expected = f"{tuple(shape)} (grey) or {tuple(shape) + (3,)} (RGB), float in [0, 1]"
    if arr.shape not in (tuple(shape), tuple(shape) + (3,)):
        raise ValueError(f"{where} has shape {arr.shape}; expected {expected}")
    if arr.dtype.kind not in "fiu" or arr.dtype == bool:
        raise ValueError(f"{where} has dtype {arr.dtype}; expected {expected}")
    arr = arr.astype(np.float32)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where} holds NaN or inf; expected {expected}")
    if arr.min() < 0 or arr.max() > 1:
        raise ValueError(f"{where} spans [{arr.min():.4g}, {arr.max():.4g}]; expected {expected}")
    return arr


def save_texture(path: str | Path, texture: np.ndarray) -> Path:
    """Write ``texture`` losslessly as ``.npy`` (float32), atomically."""
    buf = io.BytesIO()
    np.save(buf, np.asarray(texture, dtype=np.float32), allow_pickle=False)
    return write_bytes_atomic(path, buf.getvalue())


def load_texture(source, shape: tuple[int, int]) -> np.ndarray:
    """A texture from an array, a ``.npy`` file or a 16-bit (or 8-bit) PNG, checked against
    ``shape``."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"texture file {path} does not exist")
        if path.suffix == ".npy":
            try:
                arr = np.load(path, allow_pickle=False)
            except ValueError as exc:
                raise ValueError(f"texture file {path} is not a plain .npy array: {exc}") from None
        elif path.suffix == ".png":
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError(f"texture file {path} is not a readable PNG")
            scale = 65535.0 if img.dtype == np.uint16 else 255.0
            arr = img.astype(np.float64) / scale
            if arr.ndim == 3:
                arr = arr[:, :, ::-1][:, :, :3]  # OpenCV's BGR → RGB
        else:
            raise ValueError(f"texture file {path}: suffix {path.suffix!r} is not accepted; expected .npy or .png")
        return check_texture(arr, shape, where=f"texture file {path}")
    return check_texture(source, shape)
