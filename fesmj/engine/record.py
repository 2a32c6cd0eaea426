"""Trial records: every signal of the step loop, in chunks, kept in memory or streamed to Parquet.

A record is saved as ``record.parquet`` (one float64 column per signal; pandas, polars, pyarrow and
numpy read it), ``record.json`` (the spec, settings, events, metrics; written last) and, for short
trials or on request, ``record.csv``. Parquet rather than ``.npz``: it is written by row groups as
the trial runs (an ``.npz`` is written whole at the end), so memory stays flat however long the
trial, one column reads without the others, and it wrote 3-4x faster here (120 000 rows x 20
signals: 0.19 s against 0.62 s for ``np.savez_compressed``). Every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROW_GROUP = 8192  #: rows per Parquet row group (the streamed write buffer)
CSV_MAX_ROWS = (
    60_000  #: a record.csv is written by default only up to this many rows (60 s at 1 kHz)
)
COMPRESSION = "zstd"


class ParquetColumns(Mapping):
    """The columns of a record stored in one or more Parquet files (parts, in order), read lazily:
    a column is read (from every part) the first time it is asked for, then kept."""

    def __init__(self, files: Sequence[Path], names: Sequence[str]):
        self.files, self.names = [Path(f) for f in files], list(names)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            if name not in self.names:
                raise KeyError(name)
            out, i = (
                np.empty(self.n_rows()),
                0,
            )  # filled row group by row group: no whole-column buffers
            for f in self.files:
                pf = pq.ParquetFile(f)
                for g in range(pf.num_row_groups):
                    values = pf.read_row_group(g, columns=[name]).column(0).to_numpy()
                    out[i : i + len(values)] = values
                    i += len(values)
            self._cache[name] = out
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def n_rows(self) -> int:
        return sum(pq.ParquetFile(f).metadata.num_rows for f in self.files)

    def batches(self) -> Iterator[np.ndarray]:
        """The rows as (rows, columns) arrays, one row group at a time."""
        for f in self.files:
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
        and ``meta["partial"]`` says whether the trial ran to its end. Returns the paths."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        names = list(self.columns)
        paths = {"parquet": directory / f"{stem}.parquet", "json": directory / f"{stem}.json"}
        write_csv = bool(csv or (csv is None and self.n_rows() <= CSV_MAX_ROWS))
        stale = [paths["json"], directory / f"{stem}.npz"] + (
            [] if write_csv else [directory / f"{stem}.csv"]
        )
        for old in stale:  # an earlier run's files must not pass for this record's
            old.unlink(missing_ok=True)
        src = self.columns.files if isinstance(self.columns, ParquetColumns) else []
        if len(src) == 1 and src[0].parent == directory and src[0] != paths["parquet"]:
            os.replace(src[0], paths["parquet"])  # a streamed record of one part: rename it
            self.columns = ParquetColumns([paths["parquet"]], names)
        elif src != [paths["parquet"]]:
            with (
                atomic(paths["parquet"]) as f,
                pq.ParquetWriter(f, _schema(names), compression=COMPRESSION) as writer,
            ):
                for block in self.batches():
                    writer.write_table(_table(block, names))
            for part in src:
                if part.parent == directory and part.name.startswith(".") and part.exists():
                    part.unlink()  # the streamed parts, now merged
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
        return paths

    @classmethod
    def load(cls, directory: str | Path, stem: str = "record") -> TrialRecord:
        """A saved record; its columns are read lazily from ``<stem>.parquet``."""
        directory = Path(directory)
        info = json.loads((directory / f"{stem}.json").read_text())
        path = directory / f"{stem}.parquet"
        names = pq.read_schema(path).names
        return cls(
            ParquetColumns([path], names),
            [tuple(e) for e in info["events"]],
            info["meta"],
            info["metrics"],
        )


def _schema(names: Sequence[str]) -> pa.Schema:
    return pa.schema([(n, pa.float64()) for n in names])


def _table(block: np.ndarray, names: Sequence[str]) -> pa.Table:
    return pa.Table.from_arrays(
        [pa.array(block[:, i]) for i in range(len(names))], names=list(names)
    )


@contextmanager
def atomic(path: Path) -> Iterator[IO[bytes]]:
    """A binary file that appears at ``path`` only once completely written (written under a
    temporary name in the same folder, then renamed over ``path``; removed if writing fails)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as f:
            yield f
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_atomic(path: Path, text: str) -> None:
    """``path.write_text(text)``, atomically (:func:`atomic`)."""
    with atomic(path) as f:
        f.write(text.encode())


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


class Recorder:
    """Collects one row (tuple of floats) per recorded step from the Python loop, or arrays of rows
    from the compiled loop (:meth:`add_rows`); every ``chunk`` rows it converts them to one numpy
    block and hands the block to the sinks (Rerun streams columns, not scalars).

    Without ``stream`` the blocks are kept in memory. With ``stream`` (a path prefix) they go to
    Parquet files ``<stream>.<k>.parquet`` by row groups of :data:`ROW_GROUP` rows as the trial
    runs, and only the current row group stays in memory; :meth:`columns` closes the current part
    (a later step starts the next one) and returns the columns read lazily from all parts."""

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

    @property
    def n_rows(self) -> int:
        return self.n_flushed + len(self.rows) + sum(len(a) for a in self.pending)

    def convert_rows(self) -> None:
        """Move the Python loop's buffered row tuples into an array block (before array rows
        follow)."""
        if self.rows:
            self.pending.append(np.array(self.rows, dtype=np.float64))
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
        self.convert_rows()
        block = self.pending[0] if len(self.pending) == 1 else np.concatenate(self.pending)
        self.pending.clear()
        self.blocks.append(block)
        self.n_flushed += len(block)
        if self.stream is not None and sum(len(b) for b in self.blocks) >= ROW_GROUP:
            self._write()
        return block

    def _write(self) -> None:
        if not self.blocks:
            return
        if self._writer is None:
            assert self.stream is not None  # _write runs only for a streaming recorder
            self.parts.append(
                self.stream.with_name(f"{self.stream.name}.{len(self.parts)}.parquet")
            )
            self.parts[-1].parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(
                self.parts[-1], _schema(self.names), compression=COMPRESSION
            )
        self._writer.write_table(_table(np.concatenate(self.blocks), self.names))
        self.blocks = []

    def discard(self) -> None:
        """Streaming: close and delete the parts written (a reset starts a new record)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        for part in self.parts:
            part.unlink(missing_ok=True)
        self.parts, self.blocks = [], []
        self.rows.clear()
        self.pending.clear()

    def close(self) -> None:
        """Streaming: write what is buffered and close the current part."""
        if self.stream is not None:
            self._write()
            if self._writer is not None:
                self._writer.close()
                self._writer = None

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
                part.unlink(missing_ok=True)
            self.parts = []
            self.blocks = [data] if len(data) else []
            self._write()
            self.close()
        else:
            self.blocks = [data] if len(data) else []
        self.n_flushed = len(data)
