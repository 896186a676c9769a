"""The streaming CSV recorder: rows written to disk as the run goes (`cosim run`'s default)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import partial_path
from ..observers import Outcome, RunInfo
from ..results import commit_streamed, csv_header, format_rows
from .base import Recorder, register


@register
class StreamingCsvRecorder(Recorder):
    """Writes the recorded signals to a CSV file as the run goes (header ``"time"`` then
    ``"component.variable [unit]"``, readable by `fmpy.util.read_csv`), holding only one block
    of rows in memory, so memory does not grow with the run's length.

    The rows go to a temporary file beside ``path`` (``.<name>.<token>.partial``), opened at the
    first communication point, so a run refused at initialization writes nothing. ``finish``
    leaves that file a complete prefix of whole rows, whatever interrupted the run, even a
    write; `cosim.engine.results.commit_streamed` then renames it into place with its JSON.
    After the run, ``rows``, ``last_time`` and ``partial_path`` say what it holds.
    """

    name = "csv"
    description = "streamed to the CSV as the run goes, one block of rows in memory (the default)"

    def __init__(self, path: Path, record: list[str] | None = None, block_rows: int = 256):
        super().__init__(path, record)
        self.block_rows = int(block_rows)
        self.partial_path: Path | None = None
        self.rows = 0
        self.last_time: float | None = None
        self._file = None
        self._good = 0      # bytes of whole rows in the file

    def start(self, info: RunInfo) -> None:
        self._index = self.columns(info)
        self._all = np.array_equal(self._index, np.arange(len(info.names)))
        self._block = np.empty((self.block_rows, 1 + self._index.size))
        self._fill = 0
        self._header = (csv_header(self.names, self.units) + "\n").encode("utf-8")
        self.rows, self.last_time = 0, None
        self.discard()

    def _open(self) -> None:
        self.partial_path = partial_path(self.path)
        self._file = open(self.partial_path, "xb")
        self._file.write(self._header)
        self._good = self._file.tell()

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        if self._file is None:
            self._open()
        row = self._block[self._fill]
        row[0] = t
        row[1:] = signals if self._all else signals[self._index]
        self._fill += 1
        if self._fill == self.block_rows:
            self._flush()

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        if self._file is None:
            self._open()
        done = 0
        while done < times.size:
            take = min(times.size - done, self.block_rows - self._fill)
            rows = self._block[self._fill:self._fill + take]
            rows[:, 0] = times[done:done + take]
            rows[:, 1:] = table[done:done + take] if self._all else table[done:done + take][:, self._index]
            self._fill += take
            done += take
            if self._fill == self.block_rows:
                self._flush()

    def _flush(self) -> None:
        if not self._fill:
            return
        block = self._block[:self._fill]
        self._file.write(format_rows(block))
        self._good = self._file.tell()
        self.rows += self._fill
        self.last_time = float(block[-1, 0])
        self._fill = 0

    def finish(self, outcome: Outcome) -> None:
        """Whole rows only: a block cut short by an interrupt is cut off and written again."""
        if self._file is None:
            return
        self._file.seek(self._good)   # flushes what a cut-short write left in the buffer first
        self._file.truncate()
        self._flush()
        self._file.close()
        self._file = None

    def discard(self) -> None:
        """Remove the temporary file (a run not to be kept)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if self.partial_path is not None:
            self.partial_path.unlink(missing_ok=True)
            self.partial_path = None

    def commit(self, result, folder: Path, stem: str) -> tuple[Path, Path]:
        return commit_streamed(self, result, folder, stem)
