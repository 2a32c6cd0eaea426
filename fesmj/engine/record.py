"""Trial records: every signal of the step loop, in chunks, kept in memory or streamed to Parquet.

A record is saved as ``record.parquet`` (one float64 column per signal; pandas, polars, pyarrow and
numpy read it), ``record.json`` (the spec, settings, events, metrics; written last) and, for short
trials or on request, ``record.csv``. Parquet rather than ``.npz``: it is written by row groups as
the trial runs (an ``.npz`` is written whole at the end), so memory stays flat however long the
trial, one column reads without the others, and it wrote 3-4x faster here (120 000 rows x 20
signals: 0.19 s against 0.62 s for ``np.savez_compressed``). Every file is written atomically,
under a name of its own, never through a symbolic link (:mod:`fesmj.engine.output_files`); a
record that cannot be read raises :class:`~fesmj.errors.RecordError` naming the file.
"""

from __future__ import annotations

import _signal
import json
import math
import signal
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, ClassVar

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from fesmj.engine.output_files import (
    atomic,
    create_new,
    publish,
    remove,
    unique_tag,
    write_atomic,
    write_error,
)
from fesmj.engine.record_checks import reading_parquet, record_json
from fesmj.errors import OutputWriteError, RecordColumnError, RecordError

ROW_GROUP = 8192  #: rows per Parquet row group (the streamed write buffer)
CSV_MAX_ROWS = (
    60_000  #: a record.csv is written by default only up to this many rows (60 s at 1 kHz)
)
COMPRESSION = "zstd"


class ParquetColumns(Mapping):
    """The columns of a record stored in one or more Parquet files (parts, in order), read lazily:
    a column is read (from every part) the first time it is asked for, then kept. A column it does
    not have raises :class:`~fesmj.errors.RecordColumnError` (a ``KeyError``), a file that cannot
    be read :class:`~fesmj.errors.RecordError`, each naming the file."""

    def __init__(self, files: Sequence[Path], names: Sequence[str]):
        self.files, self.names = [Path(f) for f in files], list(names)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            if name not in self.names:
                raise RecordColumnError(self.files[0] if self.files else "(no file)", name, self)
            out, i = (
                np.empty(self.n_rows()),
                0,
            )  # filled row group by row group: no whole-column buffers
            for f in self.files:
                with reading_parquet(f):
                    pf = pq.ParquetFile(f)
                    for g in range(pf.num_row_groups):
                        values = pf.read_row_group(g, columns=[name]).column(0).to_numpy()
                        out[i : i + len(values)] = values
                        i += len(values)
            self._cache[name] = out
        return self._cache[name]

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def n_rows(self) -> int:
        total = 0
        for f in self.files:
            with reading_parquet(f):
                total += pq.ParquetFile(f).metadata.num_rows
        return total

    def batches(self) -> Iterator[np.ndarray]:
        """The rows as (rows, columns) arrays, one row group at a time."""
        for f in self.files:
            with reading_parquet(f):
                for batch in pq.ParquetFile(f).iter_batches(batch_size=ROW_GROUP):
                    yield np.column_stack(
                        [batch.column(i).to_numpy() for i in range(batch.num_columns)]
                    )


@dataclass
class TrialRecord:
    """The outcome of a trial: ``columns`` (name -> array over time, SI units; a dict, or
    :class:`ParquetColumns` read lazily from disk), ``events`` (name, time), ``meta`` (what was run)
    and ``metrics``."""

    columns: Mapping[str, np.ndarray]
    events: list[tuple[str, float]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def time(self) -> np.ndarray:
        return self.columns["time"]

    def n_rows(self) -> int:
        return (
            self.columns.n_rows()
            if isinstance(self.columns, ParquetColumns)
            else len(self.columns.get("time", ()))
        )

    def batches(self) -> Iterator[np.ndarray]:
        if isinstance(self.columns, ParquetColumns):
            yield from self.columns.batches()
        elif self.columns:
            data = np.column_stack([self.columns[n] for n in self.columns])
            for i in range(0, len(data), ROW_GROUP):
                yield data[i : i + ROW_GROUP]

    def save(
        self, directory: str | Path, stem: str = "record", csv: bool | None = None
    ) -> dict[str, Path]:
        """Write ``<stem>.parquet``, ``<stem>.csv`` (with ``csv=True``, or by default when the
        record has at most :data:`CSV_MAX_ROWS` rows) and, last, ``<stem>.json`` (meta, events,
        metrics) into ``directory``, each atomically (a temporary name, then a rename), streaming
        row groups (memory stays flat); a folder whose ``.json`` is present holds the whole record,
        and ``meta["partial"]`` says whether the trial ran to its end. Returns the paths. If a file
        cannot be written (a full disk: :class:`~fesmj.errors.OutputWriteError`), the files of this
        record written so far are removed too: nothing is left that passes for a record or fills
        the disk."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        names = list(self.columns)
        paths = {"parquet": directory / f"{stem}.parquet", "json": directory / f"{stem}.json"}
        write_csv = bool(csv or (csv is None and self.n_rows() <= CSV_MAX_ROWS))
        stale = [paths["json"], directory / f"{stem}.npz"] + (
            [] if write_csv else [directory / f"{stem}.csv"]
        )
        for old in stale:  # an earlier run's files must not pass for this record's
            remove(old)
        try:
            self._save_files(paths, directory, names, write_csv, stem)
        except OSError:  # OutputWriteError: the data files without their .json are no record
            for path in (paths["parquet"], directory / f"{stem}.csv", paths["json"]):
                remove(path)
            raise
        return paths

    def _save_files(
        self, paths: dict[str, Path], directory: Path, names: list[str], write_csv: bool, stem: str
    ) -> None:
        src = self.columns.files if isinstance(self.columns, ParquetColumns) else []
        if len(src) == 1 and src[0].parent == directory and src[0] != paths["parquet"]:
            publish(src[0], paths["parquet"])  # a streamed record of one part: rename it
            self.columns = ParquetColumns([paths["parquet"]], names)
        elif src != [paths["parquet"]]:
            with (
                atomic(paths["parquet"]) as f,
                pq.ParquetWriter(f, _schema(names), compression=COMPRESSION) as writer,
            ):
                for block in self.batches():
                    writer.write_table(_table(block, names))
            for part in src:
                if part.parent == directory and part.name.startswith("."):
                    remove(part)  # the streamed parts, now merged
            self.columns = ParquetColumns([paths["parquet"]], names)
        if write_csv:
            paths["csv"] = directory / f"{stem}.csv"
            with atomic(paths["csv"]) as f:
                f.write((",".join(names) + "\n").encode())
                for block in self.batches():
                    np.savetxt(f, block, delimiter=",", fmt="%.9g")
        meta = {"partial": False, **self.meta}
        write_atomic(
            paths["json"],
            strict_json({"meta": meta, "events": self.events, "metrics": self.metrics}),
        )

    @classmethod
    def load(cls, directory: str | Path, stem: str = "record") -> TrialRecord:
        """A saved record; its columns are read lazily from ``<stem>.parquet``. A folder that holds
        no whole record (missing, without its ``.json`` as a killed run leaves it, a ``.json``
        empty, truncated or without its keys, a ``.parquet`` missing or unreadable) raises
        :class:`~fesmj.errors.RecordError` naming the file and what is wrong."""
        directory = Path(directory)
        info = record_json(directory, stem)
        path = directory / f"{stem}.parquet"
        if not path.is_file():
            raise RecordError(path, f"missing: {stem}.json is there without the data it describes")
        with reading_parquet(path):
            names = pq.read_schema(path).names
        return cls(ParquetColumns([path], names), info["events"], info["meta"], info["metrics"])


def _schema(names: Sequence[str]) -> pa.Schema:
    return pa.schema([(n, pa.float64()) for n in names])


def _table(block: np.ndarray, names: Sequence[str]) -> pa.Table:
    return pa.Table.from_arrays(
        [pa.array(block[:, i]) for i in range(len(names))], names=list(names)
    )


def plain(value: Any) -> Any:
    """``value`` as plain JSON data: numpy scalars and arrays as numbers and lists, tuples as lists,
    non-finite floats as None (strict JSON has no NaN), other objects as their string."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)


def strict_json(value: Any) -> str:
    """``value`` as strict JSON text (no ``NaN`` tokens: :func:`plain`), indented, with a final
    newline."""
    return json.dumps(plain(value), indent=2, allow_nan=False) + "\n"


SIGNALS = (int(signal.SIGINT), int(signal.SIGTERM))


@contextmanager
def signals_held() -> Iterator[None]:
    """A block SIGINT and SIGTERM cannot cut in two: a signal arriving meanwhile is noted and handed
    to the handler that was in force (Python's ``KeyboardInterrupt``, :mod:`fesmj.interrupts`,
    the default action) when the block ends, so the record's bookkeeping (rows moved, a row group
    written and dropped from memory) is done whole or not at all, whatever instant the signal
    lands. (Blocking the signal with ``pthread_sigmask`` would not do: the kernel hands a signal to
    any thread not blocking it, pyarrow's and numba's included, and Python then runs the handler in
    the main thread.) Nested blocks pass a signal on to the outermost. Python runs signal handlers
    only in the main thread, so elsewhere nothing needs holding."""
    # _signal, the C module under signal: signal's wrappers turn every handler into an enum by
    # trying Handlers(handler), a raised ValueError for a function, about 55 us per block held
    if threading.current_thread() is not threading.main_thread() or None in map(
        _signal.getsignal, SIGNALS
    ):  # (None: a handler installed outside Python, which Python cannot put back)
        yield
        return
    caught: list[tuple[int, Any]] = []

    def note(signum: int, frame: Any) -> None:
        caught.append((signum, frame))

    previous = {s: _signal.signal(s, note) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            _signal.signal(s, handler)
        if caught:
            signum, frame = caught[0]
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)  # raises KeyboardInterrupt or Interrupted here
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


class Recorder:
    """Collects one row (tuple of floats) per recorded step from the Python loop, or arrays of rows
    from the compiled loop (:meth:`add_rows`); every ``chunk`` rows it converts them to one numpy
    block and hands the block to the sinks (Rerun streams columns, not scalars).

    Without ``stream`` the blocks are kept in memory. With ``stream`` (a path prefix) they go to
    Parquet files ``<stream>.<k>.<pid>-<random>.parquet`` (names of their own, created new: never
    shared with another run, never through a symbolic link) by row groups of :data:`ROW_GROUP` rows
    as the trial runs, and only the current row group stays in memory; :meth:`columns` closes the
    current part (a later step starts the next one) and returns the columns read lazily from all
    parts. A row group is written and dropped from memory with signals held, so a record cut by
    SIGINT or SIGTERM holds each row once. If a part cannot be written (a full disk), it is removed
    and :class:`~fesmj.errors.OutputWriteError` raised (naming it and the free space); the
    recorder then keeps nothing more and its columns are those of the parts closed before."""

    #: called with the stage's name at each step of moving and writing rows (tests signal there)
    hook: ClassVar[Callable[[str], None] | None] = None

    def __init__(self, names: Sequence[str], chunk: int = 1000, stream: str | Path | None = None):
        self.names = tuple(names)
        if len(set(self.names)) != len(self.names):
            dupes = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"duplicate record column names: {dupes}")
        self.chunk = chunk
        self.rows: list[tuple[float, ...]] = []  # rows of the Python loop
        self.pending: list[np.ndarray] = []  # row arrays of the compiled loop (and rows converted)
        # in memory: the record; streaming: the row group being filled
        self.blocks: list[np.ndarray] = []
        self.n_flushed = 0
        self.stream = None if stream is None else Path(stream)
        self.parts: list[Path] = []
        self._writer: pq.ParquetWriter | None = None
        self._file: IO[bytes] | None = None
        self.failed: OutputWriteError | None = None  # a part could not be written: nothing more

    def _at(self, stage: str) -> None:
        if Recorder.hook is not None:
            Recorder.hook(stage)

    @property
    def n_rows(self) -> int:
        return self.n_flushed + len(self.rows) + sum(len(a) for a in self.pending)

    def convert_rows(self) -> None:
        """Move the Python loop's buffered row tuples into an array block (before array rows
        follow)."""
        if self.rows:
            with signals_held():
                self.pending.append(np.array(self.rows, dtype=np.float64))
                self._at("rows converted")
                self.rows.clear()

    def add_rows(self, rows: np.ndarray) -> None:
        """Append rows written into an array (the compiled loop's block); the array is kept, not
        copied."""
        self.convert_rows()
        if len(rows):
            self.pending.append(rows)

    def take_block(self) -> np.ndarray | None:
        """Convert the buffered rows into a block (kept for the record) and return it."""
        if not self.rows and not self.pending:
            return None
        with signals_held():
            self.convert_rows()
            block = self.pending[0] if len(self.pending) == 1 else np.concatenate(self.pending)
            self._at("block taken")
            self.pending.clear()
            if self.failed is not None:  # the record stopped at a write error: keep nothing more
                return block
            self.blocks.append(block)
            self.n_flushed += len(block)
            self._at("block kept")
            if self.stream is not None and sum(len(b) for b in self.blocks) >= ROW_GROUP:
                self._write()
        return block

    def _write(self) -> None:
        if not self.blocks or self.failed is not None:
            return
        with signals_held():
            if self._writer is None:
                self._open_part()
            assert self._writer is not None
            table = _table(np.concatenate(self.blocks), self.names)
            self._at("before write")
            try:
                self._writer.write_table(table)
            except OSError as exc:
                raise self._fail(exc) from None
            self._at("written")
            self.blocks = []
            self._at("cleared")

    def _open_part(self) -> None:
        """Start the next part, a file of its own (:func:`fesmj.engine.output_files.create_new`)."""
        assert self.stream is not None  # parts exist only for a streaming recorder
        name = f"{self.stream.name}.{len(self.parts)}.{unique_tag()}.parquet"
        self.parts.append(self.stream.with_name(name))
        try:
            self.parts[-1].parent.mkdir(parents=True, exist_ok=True)
            self._file = create_new(self.parts[-1])
            self._writer = pq.ParquetWriter(
                self._file, _schema(self.names), compression=COMPRESSION
            )
        except OSError as exc:
            raise self._fail(exc) from None

    def _close_part(self) -> None:
        """Close the current part (its footer written); a failure removes it."""
        try:
            if self._writer is not None:
                self._writer.close()
            if self._file is not None:
                self._file.close()
        except OSError as exc:
            raise self._fail(exc) from None
        finally:
            self._writer, self._file = None, None

    def _fail(self, exc: OSError) -> OutputWriteError:
        """A part could not be written: remove it (unreadable without its footer, and it must not
        fill the disk), keep nothing more; the error to raise, naming the part."""
        part = self.parts.pop() if self.parts else Path(str(self.stream))
        self.failed = write_error(exc, part)  # the free space when it failed, before the removal
        for opened in (self._writer, self._file):
            with suppress(OSError):
                if opened is not None:
                    opened.close()
        self._writer, self._file = None, None
        remove(part)
        self.blocks = []
        self.rows.clear()
        self.pending.clear()
        return self.failed

    def discard(self) -> None:
        """Streaming: close and delete the parts written (a reset starts a new record)."""
        with suppress(OutputWriteError):  # being deleted anyway
            self._close_part()
        for part in self.parts:
            remove(part)
        self.parts, self.blocks = [], []
        self.rows.clear()
        self.pending.clear()

    def close(self) -> None:
        """Streaming: write what is buffered and close the current part."""
        if self.stream is not None:
            self._write()
            self._close_part()

    def array(self) -> np.ndarray:
        """All rows as one array (in memory; streamed records read every part)."""
        self.take_block()
        if self.stream is not None:
            self.close()
            batches = list(ParquetColumns(self.parts, self.names).batches())
            return np.concatenate(batches) if batches else np.empty((0, len(self.names)))
        if not self.blocks:
            return np.empty((0, len(self.names)))
        if len(self.blocks) > 1:
            self.blocks = [np.concatenate(self.blocks)]
        return self.blocks[0]

    def columns(self) -> Mapping[str, np.ndarray]:
        if self.stream is not None:
            self.take_block()
            self.close()
            return ParquetColumns(list(self.parts), self.names)
        self.take_block()
        if (
            len(self.blocks) > 1
        ):  # one transposing copy of all blocks; each column a contiguous row of it
            data = np.concatenate([b.T for b in self.blocks], axis=1)
        else:
            data = self.blocks[0].T.copy() if self.blocks else np.empty((len(self.names), 0))
        return {name: data[i] for i, name in enumerate(self.names)}

    def truncate(self, n_rows: int) -> None:
        """Drop everything after the first ``n_rows`` rows (used when a snapshot is restored)."""
        data = self.array()[:n_rows]
        if self.stream is not None:
            for part in self.parts:
                remove(part)
            self.parts = []
            self.blocks = [data] if len(data) else []
            self._write()
            self.close()
        else:
            self.blocks = [data] if len(data) else []
        self.n_flushed = len(data)
