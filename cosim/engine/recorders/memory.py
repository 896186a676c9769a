"""The in-memory recorder: every recorded point kept in one table (the studies' runs)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..observers import Outcome, RunInfo
from ..results import write_result
from .base import Recorder, register


def physical_memory_bytes() -> int | None:
    """This machine's physical memory [bytes] (None where the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def check_memory_table(rows: int, columns: int) -> None:
    """ValueError if a float64 table of ``rows`` x ``columns`` would take more than half of
    this machine's memory: a run that long must stream its results to disk."""
    need = 8 * rows * columns
    have = physical_memory_bytes()
    if have is not None and need > have / 2:
        raise ValueError(f"recording {rows:.4g} points of {columns - 1} signals in memory needs {need / 1e9:.3g} GB, "
                         f"more than half of this machine's {have / 1e9:.3g} GB: shorten the run, record fewer "
                         "signals, or stream the results to disk (cosim run does)")


@register
class MemoryRecorder(Recorder):
    """Keeps the recorded signals of every point in memory (for the study's short runs).

    ``record``: "component.variable" names (None: every output). After the run, ``time``
    [s], ``data[:, j]`` (the value of ``names[j]`` [``units[j]``]) hold the observed points.
    The table is made for the points the run announces (``RunInfo.n_steps + 1``) and grows if an
    algorithm takes more; each point's time is kept as it comes (an algorithm may choose its steps).
    ``commit`` writes it as CSV and JSON at the end (`write_result`).
    """

    name = "memory"
    description = "every point in memory, written as CSV at the end"

    def __init__(self, path: Path | None = None, record: list[str] | None = None):
        # MemoryRecorder(record) as before: one positional argument that is a list is the record
        if record is None and isinstance(path, (list, tuple)):
            path, record = None, path
        super().__init__(path, record)
        self.time = np.zeros(0)
        self.data = np.zeros((0, 0))
        self._rows = 0

    def start(self, info: RunInfo) -> None:
        self._index = self.columns(info)
        check_memory_table(info.n_steps + 1, self._index.size + 1)
        self.time = np.empty(info.n_steps + 1)
        self._time_slots = memoryview(self.time)   # a memoryview's item assignment is the cheapest store
        self.data = np.empty((info.n_steps + 1, self._index.size))
        # Recording every slot in order is a plain row copy, not a fancy-index gather.
        self._all = np.array_equal(self._index, np.arange(len(info.names)))
        self._rows = 0

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        try:
            self.data[k] = signals if self._all else signals[self._index]
        except IndexError:   # more points than announced: twice the room
            self._grow(2 * k + 1)
            self.data[k] = signals if self._all else signals[self._index]
        self._time_slots[k] = t
        self._rows = k + 1

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        end = k + times.size
        if end > self.data.shape[0]:
            self._grow(max(2 * k + 1, end))
        self.data[k:end] = table if self._all else table[:, self._index]
        self.time[k:end] = times
        self._rows = end

    def _grow(self, size: int) -> None:
        check_memory_table(size, self.data.shape[1] + 1)
        self._time_slots.release()
        self.time = np.concatenate([self.time, np.empty(size - self.time.size)])
        self._time_slots = memoryview(self.time)
        self.data = np.concatenate([self.data, np.empty((size - self.data.shape[0], self.data.shape[1]))])

    def finish(self, outcome: Outcome) -> None:
        self.time, self.data = self.time[:self._rows], self.data[:self._rows]

    @property
    def rows(self) -> int:
        return self._rows

    @property
    def last_time(self) -> float | None:
        return float(self.time[self._rows - 1]) if self._rows else None

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        return self.time, self.data

    def commit(self, result, folder: Path, stem: str) -> tuple[Path, Path]:
        return write_result(result, folder, stem)
