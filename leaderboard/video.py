"""Writing videos: frames (H, W, 3) uint8 RGB → an MP4, atomically."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from roadside.files import atomic_path


def write_mp4(path: Path, frames: Sequence[np.ndarray], fps: int = 50) -> Path:
    """Encode ``frames`` (mp4v) to a temporary file beside ``path``, then rename it into place."""
    if not frames:
        raise ValueError("no frames to write")
    path = Path(path)
    h, w = frames[0].shape[:2]
    with atomic_path(path, suffix=".mp4") as tmp:
        writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write MP4 files here (tried {tmp})")
        for frame in frames:
            if frame.shape[:2] != (h, w):
                raise ValueError(f"frame shape {frame.shape} differs from the first frame's {(h, w)}")
            writer.write(cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR))
        writer.release()
    return path
