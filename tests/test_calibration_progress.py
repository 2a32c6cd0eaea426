"""A calibration's progress (fesmj.fit.progress): the progress line (evaluations, best cost,
elapsed, an upper-bound estimate of what is left), the best point handed on as a partial result
whenever it improves, and ``fesmj calibrate`` keeping its best point when SIGINT ends it (exit 130,
``calibration.json`` and the participant file written, marked partial)."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fesmj.fit import RecordProblem, calibrate, load_record
from fesmj.fit.progress import FitProgress, duration, point_budget
from fesmj.participant import load_participant
from tests.test_calibration import ANGLE, FORCE, LEG, LEG_FIT, TRUTH, leg_template, write_record


def test_the_budget_counts_every_point_a_fit_may_run():
    # lsq: 40 residual calls of 1 + 2 points, the final Jacobian's 2, the start
    assert point_budget(2, "lsq", 40, 6, 10) == 40 * 3 + 2 + 1
    assert point_budget(2, "global", 40, 6, 10) == 40 * 3 + 2 + 1 + 6 * 2 * 11


def test_the_progress_line_and_the_best_point():
    now = [0.0]
    seen = []
    stream = io.StringIO()
    progress = FitProgress(10, lambda z, sim, cost: seen.append(cost), stream, lambda: now[0])
    z = np.zeros(1)
    now[0] = 4.0
    progress.points([(z, np.ones(1), np.array([2.0])), (z + 0.1, np.ones(1), np.array([1.0]))])
    now[0] = 8.0
    progress.points([(z + 0.2, np.ones(1), np.array([3.0]))])  # worse: no new best
    progress.points([(z + 0.3, np.ones(1), np.array([np.nan]))])  # non-finite: the penalty
    assert seen == [0.5]  # one call per improving batch, with the best of the batch
    assert progress.start_cost == 2.0 and progress.best_cost == 0.5
    assert progress.best is not None and progress.best[0][0] == pytest.approx(0.1)
    lines = stream.getvalue().splitlines()
    assert lines[0] == (
        "calibrate: 2 evaluations, best cost 0.5, 4 s elapsed, at most about 16 s left "
        "(up to 8 more evaluations)"
    )
    assert lines[-1].startswith("calibrate: 4 evaluations, best cost 0.5, 8 s elapsed")
    assert duration(185) == "3 min 05 s" and duration(3720) == "1 h 02 min"


def test_the_best_point_is_handed_on_as_a_partial_result(tmp_path):
    template = leg_template()
    path = write_record(tmp_path / "lab.csv", template, TRUTH)
    problem = RecordProblem(template, load_record(path, ["quadriceps"], [ANGLE]))
    partials, stream = [], io.StringIO()
    result = calibrate(
        problem,
        LEG_FIT,
        [p.start for p in LEG_FIT],
        max_evaluations=3,
        on_best=partials.append,
        progress=stream,
    )
    assert partials and all(p.partial and p.se == [None, None] for p in partials)
    costs = [p.cost for p in partials]
    assert costs == sorted(costs, reverse=True) and costs[0] == pytest.approx(result.start_cost)
    assert not result.partial and result.cost < result.start_cost
    assert partials[-1].evaluations <= result.evaluations
    assert json.loads(json.dumps(partials[-1].to_dict()))["partial"] is True
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 2 and all("best cost" in line and "left" in line for line in lines)


def test_sigint_mid_fit_keeps_the_best_point(tmp_path):
    path = write_record(tmp_path / "lab.csv", leg_template(), TRUTH)
    out = tmp_path / "out"
    argv = [
        sys.executable,
        "-m",
        "fesmj",
        "calibrate",
        "leg-fatigue-30s",
        "--participant",
        LEG,
        "--fit",
        f"{FORCE}=600:1600@700",
        "--record",
        str(path),
        "--signal",
        ANGLE,
        "--method",
        "global",  # 6 x 11 points first: it is still running when the signal comes
        "--executor",
        "serial",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ)
    )
    assert proc.stderr is not None
    lines = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        lines.append(line)
        if sum(x.startswith("calibrate: ") for x in lines) == 2 or not line:
            break  # the start and the first population are written
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, "".join(lines) + err
    assert "interrupted after" in err and "Traceback" not in err
    data = json.loads((out / "calibration.json").read_text())
    assert data["partial"] is True and data["success"] is False
    assert 1 <= data["evaluations"] < point_budget(1, "global", 40, 6, 10)
    assert 600.0 <= data["values"][FORCE] <= 1600.0
    text = (out / f"{LEG}.toml").read_text()
    assert "# PARTIAL: best point after" in text
    p = load_participant("leg_extension", out / f"{LEG}.toml")
    assert p.muscles["quadriceps"]["max_force"] == pytest.approx(data["values"][FORCE], rel=1e-6)
