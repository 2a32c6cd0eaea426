"""Sweep scaling (benchmarks/bench_sweep.py measures it): chunked tasks on the process pool and on
Ray give the serial results in order, one result at a time, and a failing job stops the pool with
its error; the pool's workers inherit the first trial's compiled loop from the driver, quietly;
references are built once per process without changing records; loading the registry imports no
scipy (a fresh worker's cost). (An interrupted chunked sweep on either backend:
tests/test_signals.py.)"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from fesmj.experiment import registry, trial
from fesmj.experiment.executors import RayExecutor, chunks, make_executor
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.sweep import sweep_jobs
from fesmj.experiment.trial import build_simulation, run_trial

from .test_trials import spec


def leg_tracking(n_ks: int, duration: float):
    options = RunOptions(
        participants=("subject1-rl",), duration=duration, executor="serial", rerun="none"
    )
    return sweep_jobs(
        registry.table("scenario")["leg-tracking"],
        options,
        {"rise.ks": [8.0 + i for i in range(n_ks)]},
    )[1]


def test_a_reused_reference_gives_the_record_of_a_fresh_one(monkeypatch):
    """References are built once per process and deep-copied into each simulation (paper 002's
    sum of sinusoids costs about 10 ms to build): same record bit for bit, no object shared."""
    first, second = leg_tracking(2, 1.0)
    monkeypatch.setattr(trial, "_REFERENCES", {})
    fresh = run_trial(second).record  # built from its data
    run_trial(first)  # the same reference, then reused
    assert len(trial._REFERENCES) == 1
    reused = run_trial(second).record
    for k in fresh.columns:
        np.testing.assert_array_equal(reused[k], fresh[k], err_msg=k)
    a, b = build_simulation(first), build_simulation(second)
    assert a.stack.controllers[0].reference is not b.stack.controllers[0].reference


def _metrics(s):
    return run_trial(s).metrics


def test_chunks_cover_every_item_once_strided():
    assert chunks(3, 2) == [[0], [1], [2]]  # few items: one task each
    plan = chunks(64, 2)
    assert len(plan) == 8 and plan[0] == list(range(0, 64, 8)) and plan[7][-1] == 63
    assert sorted(i for part in plan for i in part) == list(range(64))
    assert chunks(5, 1, per_cpu=1) == [[0, 1, 2, 3, 4]]


def _environment(key):
    return os.environ.get(key)


def test_chunked_ray_tasks_give_the_serial_results_one_by_one(monkeypatch):
    """... and the workers see the driver's FESMJ_* variables as they are at each map (``--loop`` is
    set for a run after its executor exists, and reaches the workers as FESMJ_LOOP)."""
    import ray

    if ray.is_initialized():
        ray.shutdown()
    specs = [
        spec(f"t{i}", seed=i, duration=0.8).with_values({"rise.ks": 8.0 + 2 * i}) for i in range(6)
    ]
    serial = make_executor("serial").map(_metrics, specs)
    monkeypatch.setattr(RayExecutor, "per_cpu", 1)  # 6 items on 2 CPUs: 2 tasks of 3 items
    seen, progress = [], []
    executor = make_executor("ray", workers=2)
    assert chunks(len(specs), executor.cpus(), executor.per_cpu) == [[0, 2, 4], [1, 3, 5]]
    try:
        out = executor.map(
            _metrics, specs, lambda i, n: progress.append((i, n)), lambda i, r: seen.append((i, r))
        )
        assert executor.map(_environment, ["FESMJ_PROBE"] * 3) == [None] * 3
        monkeypatch.setenv("FESMJ_PROBE", "seen")  # after the instance started
        assert executor.map(_environment, ["FESMJ_PROBE"] * 3) == ["seen"] * 3
        monkeypatch.setenv("FESMJ_PROBE", "changed")
        assert executor.map(_environment, ["FESMJ_PROBE"] * 3) == ["changed"] * 3
    finally:
        executor.ray.shutdown()
    assert out == serial and len({m["rms_error_deg"] for m in out}) == 6
    assert sorted(i for i, _ in seen) == list(range(6)) and all(serial[i] == r for i, r in seen)
    assert progress == [(k, 6) for k in range(1, 7)]


def test_loading_the_registry_imports_no_scipy():
    """Every fresh worker (a Ray worker, a spawned process) loads the registry on its first trial;
    scipy.optimize and scipy.signal (about 1 s to import here) are imported only by the fits that
    use them."""
    code = (
        "import sys; from fesmj.experiment.registry import preload; preload(); "
        "print(sorted(m for m in sys.modules "
        "if m in ('scipy.optimize', 'scipy.signal', 'scipy.stats')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr


def _fails_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


def test_a_failing_job_stops_the_chunked_pool_with_its_error():
    with pytest.raises(ValueError, match="three"):
        make_executor("process", workers=2).map(
            _fails_on_three, list(range(20))
        )  # 8 chunks of 2-3 items
    assert make_executor("process", workers=2).map(_fails_on_three, [0, 1, 2]) == [0, 1, 2]


def test_the_pool_loads_the_first_trial_in_the_driver_quietly(monkeypatch, caplog):
    """Forked workers inherit the first trial's compiled loop from the driver (a fresh worker would
    load it itself, 1-2.5 s, in every map); the driver's warm-up gives no warning of its own (a
    coarse stimulator warns once, in the worker that runs the trial)."""
    calls = []
    real = trial.build_simulation

    def spy(s, record_to=None):
        calls.append(s.name)
        return real(s, record_to)

    monkeypatch.setattr(trial, "build_simulation", spy)
    monkeypatch.setattr(trial, "_PREPARED", set())
    coarse = {**spec().stimulator, "resolution": 25.0}
    specs = [spec(f"w{i}", duration=0.6, stimulator=coarse) for i in range(3)]
    with caplog.at_level("WARNING", logger="fesmj"):
        out = make_executor("process", workers=2).map(_metrics, specs)
    assert calls == ["w0"]  # in this process; the workers' calls are in theirs
    assert not [r for r in caplog.records if r.name == "fesmj"]
    make_executor("process", workers=2).map(_metrics, specs)
    assert calls == ["w0"]  # once per structure and process
    assert out == make_executor("serial").map(_metrics, specs)
