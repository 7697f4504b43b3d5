"""Videos that browsers play: H.264 (yuv420p) in an MP4, the same frames giving the same bytes."""

from __future__ import annotations

import hashlib

import av
import numpy as np
import pytest

from roadside.leaderboard.video import write_mp4


def moving_square(n: int = 12, h: int = 64, w: int = 96) -> list[np.ndarray]:
    """Smooth frames (a gradient with a square sliding across): what a lossy codec keeps well."""
    y, x = np.mgrid[0:h, 0:w]
    frames = []
    for t in range(n):
        f = np.stack([x * 255 // w, y * 255 // h, np.full_like(x, 128)], axis=-1).astype(np.uint8)
        f[20:40, 4 * t:4 * t + 20] = (250, 30, 30)
        frames.append(f)
    return frames


def decode(path) -> tuple[av.video.stream.VideoStream, list[np.ndarray]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        return stream, frames


def test_writes_h264_that_decodes_to_the_frames(tmp_path):
    frames = moving_square()
    path = write_mp4(tmp_path / "v.mp4", frames, fps=10)
    stream, decoded = decode(path)
    assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
    assert stream.average_rate == 10 and len(decoded) == len(frames)
    assert (stream.width, stream.height) == (96, 64)
    for got, want in zip(decoded, frames):
        assert np.abs(got.astype(int) - want).mean() < 4
    assert b"moov" in path.read_bytes()[:64]  # the index first (+faststart): browsers play while loading


def test_odd_sizes_are_edge_padded(tmp_path):
    frames = [f[:63, :95] for f in moving_square()]
    stream, decoded = decode(write_mp4(tmp_path / "odd.mp4", frames, fps=5))
    assert (stream.width, stream.height) == (96, 64) and decoded[0].shape == (64, 96, 3)
    assert np.abs(decoded[0][:63, :95].astype(int) - frames[0]).mean() < 4
    assert np.abs(decoded[0][63, :95].astype(int) - frames[0][62]).mean() < 8  # the last row repeated


def test_the_same_frames_give_the_same_bytes(tmp_path):
    frames = moving_square()
    digests = {hashlib.sha256(write_mp4(tmp_path / f"{k}.mp4", frames, fps=10).read_bytes()).hexdigest()
               for k in range(2)}
    assert len(digests) == 1


@pytest.mark.parametrize("frames, message", [([], "no frames"),
                                             (moving_square(2) + [np.zeros((32, 32, 3), np.uint8)],
                                              "differs from the first"),
                                             ([np.zeros((32, 32), np.uint8)], r"\(height, width, 3\)")])
def test_bad_frames_are_refused_and_nothing_is_left(tmp_path, frames, message):
    with pytest.raises(ValueError, match=message):
        write_mp4(tmp_path / "bad.mp4", frames)
    assert list(tmp_path.iterdir()) == []
