"""Records: streamed to Parquet as the trial runs (memory stays flat), read lazily, saved
atomically, CSV for short trials or on request, strict JSON, read back by pandas and numpy."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from fesmj import TrialRecord
from fesmj.engine.record import CSV_MAX_ROWS, ROW_GROUP, ParquetColumns, strict_json

from .conftest import open_loop_leg


def ramp(t: float) -> float:
    return min(60.0, 2.0 * t)


class Watch:
    """A sink that notes the most rows the recorder holds in memory at any block."""

    def start(self, sim):
        self.sim, self.most = sim, 0

    def write(self, block):
        rec = self.sim.recorder
        self.most = max(self.most, sum(len(b) for b in rec.blocks) + len(rec.rows))

    def close(self):
        pass


def test_a_streamed_record_holds_at_most_one_row_group_in_memory(leg_participant, tmp_path):
    """40 s at 1 kHz (40 000 rows, five row groups): the recorder never holds more than one row
    group plus one block, and the streamed record equals the one kept in memory."""
    watch = Watch()
    streamed = open_loop_leg(leg_participant, ramp, record_to=tmp_path / "part")
    streamed.add_sink(watch)
    record = streamed.run(40.0)
    assert watch.most <= ROW_GROUP + streamed.plan.chunk
    assert isinstance(record.columns, ParquetColumns) and record.n_rows() == 40_000
    assert (
        sum(pq.ParquetFile(p).metadata.num_row_groups for p in record.columns.files)
        >= 40_000 // ROW_GROUP
    )
    kept = open_loop_leg(leg_participant, ramp, duration=40.0).record()
    for name in kept.columns:
        np.testing.assert_array_equal(record[name], kept[name], err_msg=name)


def test_a_saved_record_is_read_lazily_and_by_pandas(leg_participant, tmp_path):
    sim = open_loop_leg(
        leg_participant, ramp, record_to=tmp_path / "trial" / ".record", duration=2.0
    )
    record = sim.record()
    record.metrics["nothing"] = float("nan")
    paths = record.save(tmp_path / "trial")
    assert sorted(p.name for p in (tmp_path / "trial").iterdir()) == [
        "record.csv",
        "record.json",
        "record.parquet",
    ]
    loaded = TrialRecord.load(tmp_path / "trial")
    assert loaded.columns._cache == {}  # nothing read yet
    np.testing.assert_array_equal(loaded["sensor/knee_angle"], record["sensor/knee_angle"])
    assert list(loaded.columns._cache) == ["sensor/knee_angle"]
    frame = pd.read_parquet(paths["parquet"])
    np.testing.assert_array_equal(frame["time"].to_numpy(), record.time)
    csv = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    np.testing.assert_allclose(csv[:, 0], record.time)
    info = json.loads(
        paths["json"].read_text(), parse_constant=lambda c: pytest.fail(f"{c} in record.json")
    )
    assert info["metrics"]["nothing"] is None and info["meta"]["partial"] is False


def test_csv_only_for_short_records_unless_asked(tmp_path):
    rows = CSV_MAX_ROWS + 1
    record = TrialRecord({"time": np.arange(rows) * 1e-3, "x": np.zeros(rows)})
    assert "csv" not in record.save(tmp_path / "long")
    assert record.save(tmp_path / "asked", csv=True)["csv"].is_file()
    short = TrialRecord({"time": np.arange(10) * 1e-3, "x": np.ones(10)})
    (tmp_path / "long" / "record.csv").write_text("stale")
    assert "csv" in short.save(tmp_path / "short") and "csv" not in short.save(
        tmp_path / "never", csv=False
    )
    record.save(tmp_path / "long")  # a stale CSV of an earlier run is removed
    assert not (tmp_path / "long" / "record.csv").exists()


def test_a_failed_save_leaves_no_file_that_looks_complete(tmp_path, monkeypatch):
    """Writing stops half-way (a full disk, a kill): no record.parquet, no record.json, no
    temporary."""
    record = TrialRecord({"time": np.arange(20_000) * 1e-3, "x": np.zeros(20_000)})
    calls = []

    def fail(self, table, *a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("no space left on device")
        return original(self, table, *a, **k)

    original = pq.ParquetWriter.write_table
    monkeypatch.setattr(pq.ParquetWriter, "write_table", fail)
    with pytest.raises(OSError, match="no space"):
        record.save(tmp_path / "t")
    assert list((tmp_path / "t").iterdir()) == []


def test_strict_json_has_no_nan_tokens():
    text = strict_json({"a": float("nan"), "b": [float("inf"), 1.0], "c": np.float64("nan")})
    assert json.loads(text) == {"a": None, "b": [None, 1.0], "c": None}
