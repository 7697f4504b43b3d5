"""Writing videos: frames (H, W, 3) uint8 RGB → an H.264 MP4 that browsers play, atomically.

H.264 (libx264, yuv420p) in an MP4 with its index first (``+faststart``), so a browser can
start playing before the file has loaded; MPEG-4 Part 2 (OpenCV's ``mp4v``) plays nowhere in
Chromium. One encoder thread and a fixed CRF make the bytes a function of the frames alone:
the same frames give the same file (with the same PyAV/FFmpeg/x264 builds).
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from roadside.files import atomic_path

CRF = 23  # x264's default quality: visually clean at a small size
PIX_FMT = "yuv420p"  # the chroma layout every browser decodes; it needs even width and height


def even(frame: np.ndarray) -> np.ndarray:
    """``frame`` with its last row and/or column repeated where its height or width is odd."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_mp4(path: Path, frames: Sequence[np.ndarray], fps: int = 50) -> Path:
    """Encode ``frames`` (uint8 RGB, all one shape) as H.264 to a temporary file beside
    ``path``, then rename it into place; odd sizes are edge-padded to even ones."""
    if not len(frames):
        raise ValueError("no frames to write")
    path = Path(path)
    if np.ndim(frames[0]) != 3 or np.shape(frames[0])[2] != 3:
        raise ValueError(f"frame 0 has shape {np.shape(frames[0])}; expected (height, width, 3) RGB")
    h, w = frames[0].shape[:2]
    for i, frame in enumerate(frames):  # checked before encoding, so a bad list writes nothing
        if frame.shape != (h, w, 3):
            raise ValueError(f"frame {i}'s shape {frame.shape} differs from the first frame's {(h, w, 3)}")
    with atomic_path(path, suffix=".mp4") as tmp:
        with av.open(tmp, mode="w", format="mp4", options={"movflags": "+faststart"}) as container:
            stream = container.add_stream("libx264", rate=Fraction(fps))
            stream.width, stream.height = w + w % 2, h + h % 2
            stream.pix_fmt = PIX_FMT
            stream.codec_context.thread_count = 1  # several threads may place slices differently
            stream.options = {"crf": str(CRF), "threads": "1"}
            for i, frame in enumerate(frames):
                picture = av.VideoFrame.from_ndarray(np.ascontiguousarray(even(np.asarray(frame, np.uint8))),
                                                     format="rgb24").reformat(format=PIX_FMT)
                picture.pts = i
                picture.time_base = Fraction(1, fps)
                container.mux(stream.encode(picture))
            container.mux(stream.encode(None))  # flush the encoder's delayed frames
    return path
