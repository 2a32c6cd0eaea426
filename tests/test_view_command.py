"""``fesmj view RECORD_FOLDER``: a saved record's full-rate ``.rrd`` holds every value of the
Parquet record at every step, is cached beside it and rebuilt when the record is newer; and a
trial saved with ``--rerun save`` holds its 3D poses at the stated rate."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fesmj.cli import main
from fesmj.engine.record import TrialRecord
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.view.plot_groups import signal_groups

from .test_rerun import _signal_rows, body_poses, read_rrd


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """The folder of a run of one 1.2 s leg-tracking trial saved with its .rrd (the run's own
    recording)."""
    out = tmp_path_factory.mktemp("view")
    registry.table("scenario")["leg-tracking"].run(
        RunOptions(
            rerun="save",
            duration=1.2,
            out=out,
            progress=False,
            executor="serial",
            figures=False,
        )
    )
    return out / "leg-tracking" / "latest"  # the run's own folder


def test_view_builds_a_full_rate_rrd_equal_to_the_record(saved_run, capsys):
    folder = saved_run / "rise-subject3-rl"
    assert main(["view", str(folder), "--save"]) == 0
    assert "(built," in capsys.readouterr().err
    path = folder / "full-rate.rrd"
    record = TrialRecord.load(folder)
    names, meta = list(record.columns), record.meta
    groups, _, scale = signal_groups(names, meta["plot_groups"], meta["units"])
    data = read_rrd(path)
    time = record.time
    assert len(time) == 1200
    for group, cols in groups.items():
        times, rows = _signal_rows(data, group)
        np.testing.assert_allclose(times, time, rtol=0, atol=1e-9, err_msg=group)
        for j, i in enumerate(cols):
            np.testing.assert_allclose(
                rows[:, j], record[names[i]] * scale[i], rtol=1e-15, atol=0, err_msg=names[i]
            )
    assert "tracking" in groups and "error" in groups
    assert not any(e.startswith("/world") for e in data)  # the plots only: a record has no geometry

    # cached: not rebuilt while the record is older, rebuilt once the record is newer
    built = path.stat().st_mtime_ns
    assert main(["view", str(folder), "--save"]) == 0
    assert "(up to date," in capsys.readouterr().err and path.stat().st_mtime_ns == built
    later = built + 2_000_000_000
    os.utime(folder / "record.json", ns=(later, later))
    assert main(["view", str(folder), "--save"]) == 0
    assert "(built," in capsys.readouterr().err
    assert not [p for p in folder.iterdir() if p.name.startswith(".full-rate")]


def test_view_of_a_folder_without_a_record_is_a_typed_error(saved_run, tmp_path, capsys):
    assert main(["view", str(tmp_path), "--save"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fesmj: error: record") and "not a record folder" in err
    assert "Traceback" not in err and not (tmp_path / "full-rate.rrd").exists()


def test_a_saved_recording_holds_the_poses_at_the_stated_rate(saved_run):
    """``--rerun save``: the 3D frames every round(1 / (60 Hz * 1 ms)) = 17 steps, from the first
    step to the end; the signals as their envelope at 50 Hz (two rows per 20 ms)."""
    data = read_rrd(saved_run / "leg-tracking.rrd")
    times = body_poses(data, "shank")[0]
    record = TrialRecord.load(saved_run / "rise-subject3-rl")
    np.testing.assert_allclose(times, record.time[::17], atol=1e-9)
    tracking, rows = _signal_rows(data, "tracking")
    assert len(tracking) == 2 * 1200 // 20
