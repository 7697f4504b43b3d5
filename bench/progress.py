"""Progress of a grid: a bar per running cell under the overall one, fed from the workers.

A worker cannot draw in the parent's terminal, so its side is a ``Reporter`` that puts
``(key, stage, done, total)`` messages on a sink: a queue the parent drains into
``CellBars`` (``CellBars.pump``), or, for cells run in this process, ``DirectSink``
straight into the bars. The reporter throttles, so a fast loop does not flood the queue.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from tqdm import tqdm

from roadside.bench.cell import Cell


def label(cell: Cell) -> str:
    """``attack/scenario``, with the cell's own parameters when it has any (ablations)."""
    params = ",".join(f"{k}={v}" for k, v in cell.params)
    return f"{cell.attack}/{cell.scenario}" + (f" {params}" if params else "")


class CellBars:
    """A progress bar per running cell, below the overall bar; fed ``(cell, stage, done, total)``.

    A message names its cell by the ``Cell`` itself, not its cache key: a worker that computed
    the key afresh could disagree with this process (the key holds the code's version, and a
    tracked file may change while a run goes on)."""

    def __init__(self, cells: list[Cell], enabled: bool):
        self.labels = {c: label(c) for c in cells}
        self.enabled = enabled
        self.bars: dict[Cell, tuple] = {}  # cell → (tqdm bar, stage, position)
        self.finished: set[Cell] = set()  # late messages of these are dropped
        self.lock = threading.Lock()

    def update(self, key: Cell, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        with self.lock:
            if key in self.finished:
                return
            bar, old_stage, pos = self.bars.get(key, (None, None, None))
            if bar is None:
                taken = {p for _, _, p in self.bars.values()}
                pos = next(i for i in range(1, len(self.bars) + 2) if i not in taken)
                bar = tqdm(total=total, position=pos, leave=False, desc=self.labels.get(key, str(key)))
            if stage != old_stage:
                bar.reset(total=total)
                bar.set_description(f"{self.labels.get(key, str(key))} {stage}")
            bar.n = done
            bar.refresh()
            self.bars[key] = (bar, stage, pos)

    def finish(self, key: Cell) -> None:
        with self.lock:
            self.finished.add(key)
            bar = self.bars.pop(key, (None,))[0]
            if bar is not None:
                bar.close()

    def pump(self, source) -> Callable[[], None]:
        """Drain ``source`` (a queue with ``get(timeout=…)``) into the bars in a thread; the
        returned function stops it once the queue is empty and waits for it."""
        stop = threading.Event()

        def loop():
            while True:
                try:
                    msg = source.get(timeout=0.1)
                except Exception:  # queue.Empty, Ray's own Empty, or the queue gone
                    if stop.is_set():
                        return
                    continue
                self.update(*msg)

        thread = threading.Thread(target=loop, daemon=True)
        thread.start()

        def halt() -> None:
            stop.set()
            thread.join(timeout=60)

        return halt


class DirectSink:
    """A sink for cells run in this process: straight into the bars."""

    def __init__(self, bars: CellBars):
        self.bars = bars

    def put(self, msg) -> None:
        self.bars.update(*msg)


class Reporter:
    """The worker's side of CellBars: at most five messages a second per cell, and the last."""

    def __init__(self, key: Cell, sink):
        self.key, self.sink, self.last = key, sink, 0.0

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done >= total or now - self.last > 0.2:
            self.last = now
            self.sink.put((self.key, stage, done, total))
