"""Sweep scaling: the same short trials serially, on the process pool (1 and 2 workers) and on Ray
(2 workers, a local instance), side by side in one command.

    python benchmarks/bench_sweep.py [--trials 64] [--duration 2.5] [--rounds 1] [--batch]

The trials are ``fesmj sweep leg-tracking`` jobs (RISE on paper 002's two-period trajectory, Riener
fatigue, encoder and noisy velocity): two participants (subject1-rl, subject2-ll) times
``--trials / 2`` values of ``rise.ks`` spread over 8-24, each ``--duration`` s long. For every
backend it prints the executor's start-up time (Ray: ``ray.init``), the wall time of
``executor.map`` over the jobs, trials/s, speed-up and per-core efficiency (serial time / (workers x
parallel time)), with and without start-up, and whether every metric equals the serial run's bit for
bit. It also says where the parallel time went, from wall-clock stamps taken inside the workers: the
time until each worker started its first trial (process start, imports, Ray's worker start), the
time workers spent inside trials, and the rest (task submission, pickling, result collection, idle
tail).

``--batch`` adds a measurement of ``mujoco.batch.Batch`` (many simulations of one model stepped
together on a thread pool) with the leg's FES arithmetic vectorised in numpy, per sim-step, next to
the per-step cost of the trial loop, and how many elements of ``np.exp`` differ from ``math.exp``.

``process-1`` is the process-pool executor asked for one worker: it then runs the jobs in this
process (no pool), so it equals ``serial`` by design.

The machine is shared: run it a few times (``--rounds``) and compare the spread, not one number.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import pickle
import statistics
import struct
import time
from typing import Any

import numpy as np

from fesmj.experiment import registry
from fesmj.experiment.executors import make_executor
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.sweep import _run_job, sweep_jobs

#: (name, executor, workers): ``ray-2`` is the first map on a new local instance (its workers start,
#: import fesmj and load the compiled loop during it), ``ray-2-warm`` a second map on the same
#: instance.
BACKENDS = (
    ("serial", "serial", 1),
    ("process-1", "process", 1),
    ("process-2", "process", 2),
    ("ray-2", "ray", 2),
    ("ray-2-warm", "ray", 2),
)


def timed_job(job) -> tuple[int, float, float, float, Any]:
    """``_run_job(job)`` with the worker's process id, wall-clock start and end stamps and the CPU
    time the trial took in the worker."""
    t0, c0 = time.time(), time.process_time()
    rows = _run_job(job)
    return os.getpid(), t0, time.time(), time.process_time() - c0, rows


def load() -> float:
    """The machine's 1-minute load average (other users of the shared cores)."""
    try:
        return float(open("/proc/loadavg").read().split()[0])
    except (OSError, ValueError):
        return math.nan


def jobs_of(n: int, duration: float) -> list:
    ks = [round(8.0 + 16.0 * i / max(1, n // 2 - 1), 3) for i in range(n // 2)]
    options = RunOptions(
        participants=("subject1-rl", "subject2-ll"),
        duration=duration,
        executor="serial",
        rerun="none",
        progress=False,
    )
    _, jobs = sweep_jobs(registry.table("scenario")["leg-tracking"], options, {"rise.ks": ks})
    return jobs


def bits(x: Any) -> Any:
    """Metrics as comparable bits (NaN equals NaN, -0.0 differs from 0.0)."""
    if isinstance(x, float):
        return struct.pack("<d", x)
    if isinstance(x, dict):
        return {k: bits(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [bits(v) for v in x]
    return x


def run_backend(kind: str, workers: int, jobs: list, executor=None) -> dict[str, Any]:
    """One map of the jobs (on ``executor`` if given: a warm Ray instance, start-up 0)."""
    t0 = time.time()
    executor = executor or make_executor(kind, workers)
    t1 = time.time()
    before = os.times()
    out = executor.map(timed_job, jobs)
    t2 = time.time()
    deadline = time.time() + 10.0
    while (
        multiprocessing.active_children() and time.time() < deadline
    ):  # the pool's idle workers exit
        time.sleep(0.005)  # after the map: count their CPU
    after = os.times()
    # CPU of this process and of its (joined) children: the pool's workers; not Ray's, which are not
    # ours
    total = sum(
        getattr(after, f) - getattr(before, f)
        for f in ("user", "system", "children_user", "children_system")
    )
    spans: dict[int, list[tuple[float, float]]] = {}
    busy = cpu = 0.0
    for pid, start, end, used, _ in out:
        spans.setdefault(pid, []).append((start, end))
        busy += end - start
        cpu += used
    gaps = [
        b[0] - a[1] for v in spans.values() for a, b in zip(sorted(v), sorted(v)[1:], strict=False)
    ]
    return {
        "executor": executor,
        "startup": t1 - t0,
        "overhead": (total - cpu) / len(jobs) if kind != "ray" else math.nan,
        "map": t2 - t1,
        "rows": [o[4] for o in out],
        "busy": busy,
        "cpu": cpu,
        "first": statistics.mean(min(v)[0] - t1 for v in spans.values()),
        "processes": len(spans),
        "gap": statistics.median(gaps) if gaps else 0.0,
        "tail": t2 - max(e for v in spans.values() for _, e in v),
        "result_bytes": len(pickle.dumps(out[0][4])),
        "load": load(),
    }


def sweep_scaling(n: int, duration: float, rounds: int, backends: list[str]) -> None:
    jobs = jobs_of(n, duration)
    steps = int(round(duration / 0.001))
    t = time.perf_counter()
    _run_job(
        jobs[0]
    )  # this process's first trial: lazy imports, the compiled loop loaded (or compiled)
    first = time.perf_counter() - t
    t = time.perf_counter()
    _run_job(jobs[0])
    print(
        f"first trial in this process {first:.2f} s, "
        f"the same trial again {time.perf_counter() - t:.3f} s "
        f"(the process-pool workers fork from this warm process)"
    )
    print(
        f"{len(jobs)} leg-tracking trials of {duration:g} s "
        f"(RISE, 2 participants x {len(jobs) // 2} rise.ks values), "
        f"{os.cpu_count()} CPUs; job {len(pickle.dumps(jobs[0]))} B pickled"
    )
    results: dict[str, list[dict[str, Any]]] = {
        name: [] for name, _, _ in BACKENDS if name in backends
    }
    for r in range(rounds):
        ray = None
        for name, kind, workers in BACKENDS:
            if name == "ray-2-warm":
                if name in results:
                    results[name].append(
                        run_backend(kind, workers, jobs, ray or make_executor("ray", 2))
                    )
                    ray = results[name][-1]["executor"]
            elif name in results:
                results[name].append(run_backend(kind, workers, jobs))
                if kind == "ray":
                    ray = results[name][-1]["executor"]
        if ray is not None:
            ray.ray.shutdown()
        print(
            f"round {r + 1} (load average {load():.2f}): "
            + ", ".join(f"{k} {v[-1]['map']:.2f} s" for k, v in results.items()),
            flush=True,
        )
    serial = (
        statistics.median(x["map"] for x in results["serial"]) if "serial" in results else math.nan
    )
    reference = results["serial"][0]["rows"] if "serial" in results else None
    print(
        f"\n{'backend':<10} {'start-up s':>10} {'map s (min-max)':>20} {'trials/s':>9} "
        f"{'speed-up':>9} {'eff/core':>9} {'eff incl. start':>15} {'identical':>9}"
    )
    for name, _kind, workers in BACKENDS:
        if name not in results:
            continue
        rs = results[name]
        wall = statistics.median(x["map"] for x in rs)
        start = statistics.median(x["startup"] for x in rs)
        same = (
            all(bits(x["rows"]) == bits(reference) for x in rs) if reference is not None else None
        )
        spread = f"{wall:.2f} ({min(x['map'] for x in rs):.2f}-{max(x['map'] for x in rs):.2f})"
        effs = [serial / (workers * x["map"]) for x in rs]
        print(
            f"{name:<10} {start:>10.2f} {spread:>20} {len(jobs) / wall:>9.1f} "
            f"{serial / wall:>9.2f} {statistics.median(effs):>9.1%} "
            f"{serial / (workers * (wall + start)):>15.1%} {str(same):>9}"
            f"   (per round {min(effs):.0%}-{max(effs):.0%})"
        )
    print(
        "\nwhere the time went (medians over rounds; "
        "a worker's wall time = first-trial delay + trials + gaps + tail)"
    )
    print(
        f"{'backend':<10} {'first trial s':>13} {'trials % of workers x map':>26} "
        f"{'trial wall/CPU':>14} {'gap between trials ms':>21} {'tail ms':>8} "
        f"{'CPU outside trials ms/trial':>27}"
    )
    for name, _kind, workers in BACKENDS:
        if name not in results:
            continue
        rs = results[name]

        def med(f, rs=rs):
            return statistics.median(f(x) for x in rs)

        print(
            f"{name:<10} {med(lambda x: x['first']):>13.3f} "
            f"{med(lambda x, workers=workers: x['busy'] / (workers * x['map'])):>26.1%} "
            f"{med(lambda x: x['busy'] / x['cpu']):>14.2f} {med(lambda x: x['gap']) * 1e3:>21.2f} "
            f"{med(lambda x: x['tail']) * 1e3:>8.1f} {med(lambda x: x['overhead']) * 1e3:>27.2f}"
        )
    if "serial" in results:
        busy = statistics.median(x["busy"] for x in results["serial"]) / len(jobs)
        print(
            f"\none trial: {busy * 1e3:.1f} ms inside the worker "
            f"({busy / steps * 1e6:.2f} us per physics step, build and metrics included); "
            f"a result is {results['serial'][0]['result_bytes']} B pickled"
        )


COLD = """
import pickle, sys, time
t0 = time.perf_counter()
from fesmj.experiment.sweep import _run_job
t1 = time.perf_counter()
jobs = pickle.loads(sys.stdin.buffer.read())
_run_job(jobs[0])
t2 = time.perf_counter()
_run_job(jobs[1])
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def cold_start(duration: float) -> None:
    """What a fresh worker process (a Ray worker; not a forked pool worker) pays before its trials:
    importing fesmj, then its first trial (the registry's modules, numba and the compiled loop's
    cached machine code), against a second trial."""
    import subprocess
    import sys

    jobs = jobs_of(2, duration)
    out = subprocess.run(
        [sys.executable, "-c", COLD], input=pickle.dumps(jobs), capture_output=True, timeout=300
    )
    try:
        imp, first, second = (float(v) for v in out.stdout.decode().split())
    except ValueError:
        print("cold start: failed", out.stderr.decode()[-500:])
        return
    print(
        f"a fresh process: import fesmj {imp:.2f} s, first trial {first:.2f} s, "
        f"second trial {second:.3f} s "
        f"(so {imp + first - second:.2f} s of start-up per fresh worker)"
    )


def cli_runs(n: int, duration: float, rounds: int) -> None:
    """End to end, as a user sees it: ``fesmj sweep`` in a fresh process per backend (imports, the
    compiled loop loaded in each worker, Ray's start-up, writing the table), wall time of the
    command."""
    import subprocess
    import sys
    import tempfile

    ks = ",".join(f"{8.0 + 16.0 * i / max(1, n // 2 - 1):.3f}" for i in range(n // 2))
    print(
        f"\nend to end: fesmj sweep leg-tracking, 2 participants x {n // 2} rise.ks values, "
        f"{duration:g} s each"
    )
    times: dict[str, list[float]] = {}
    for _ in range(rounds):
        for name, kind, workers in (
            ("serial", "serial", 1),
            ("process-2", "process", 2),
            ("ray-2", "ray", 2),
        ):
            with tempfile.TemporaryDirectory() as out:
                cmd = [
                    sys.executable,
                    "-m",
                    "fesmj.cli",
                    "sweep",
                    "leg-tracking",
                    "--participant",
                    "subject1-rl",
                    "--participant",
                    "subject2-ll",
                    "--set",
                    f"rise.ks={ks}",
                    "--duration",
                    str(duration),
                    "--executor",
                    kind,
                    "--workers",
                    str(workers),
                    "--no-progress",
                    "--out",
                    out,
                ]
                t = time.perf_counter()
                done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                times.setdefault(name, []).append(time.perf_counter() - t)
                if done.returncode != 0:
                    print(f"  {name}: failed: {done.stderr[-300:]}")
    serial = statistics.median(times["serial"])
    for name, ts in times.items():
        wall = statistics.median(ts)
        workers = 1 if name == "serial" else 2
        print(
            f"  {name:<10} {wall:6.2f} s ({min(ts):.2f}-{max(ts):.2f}), "
            f"speed-up {serial / wall:4.2f}, "
            f"per-core efficiency {serial / (workers * wall):5.1%}"
        )


# ------------------------------------------------------------------ mujoco.batch.Batch


def batch_measurement(nsims: list[int], seconds: float, threads: int) -> dict[str, float]:
    """Many leg simulations of one model stepped by ``mujoco.batch.Batch`` with the leg's FES
    arithmetic vectorised over the simulations in numpy, per sim-step: RISE (paper 002 eq 22 form),
    the stimulator's clip and 0.1 mA quantisation, a recruitment ramp into MuJoCo's native
    activation (the model's helper actuator, as the trial loop's default native pools), Riener's
    fatigue (d phi/dt = (phi_min - phi) x / T_f + (1 - phi)(1 - x) / T_r), a Gaussian force-length
    factor, a linear force-velocity factor, exponential passive moments into ``qfrc_applied``. The
    gains and constants are representative, not the participants' (this measures cost, not
    behaviour). Compared with the same number of sim-steps of the trial loop on one core."""
    import mujoco
    import mujoco.batch

    from fesmj.experiment.trial import build_simulation

    spec = jobs_of(2, seconds)[0]
    build_simulation(spec).run(
        seconds
    )  # this process's first trial: imports, the compiled loop loaded
    sim = build_simulation(spec.with_values({"duration": 10.0}))
    model = sim.model
    steps = int(round(seconds / model.opt.timestep))
    print(
        f"\nmujoco.batch.Batch on the leg ({model.nq} DoF, {model.nu} actuators, "
        f"{model.na} activation, "
        f"{model.nsensor} sensors), {threads} threads, {steps} steps per sim"
    )
    t = time.perf_counter()
    sim.run(10.0)  # long enough for the run's fixed costs (the record's assembly) not to count
    loop = (time.perf_counter() - t) / 10000
    out = {"loop": loop}
    print(
        f"  trial loop (this build, one core):   {loop * 1e6:6.2f} us per sim-step "
        f"(two processes: {loop / 2 * 1e6:.2f} us per sim-step at best)"
    )
    data = mujoco.MjData(model)
    for n in nsims:
        b = mujoco.batch.Batch(model, n, threads)  # not persistent: faster here (state rows only)
        qpos, qvel, act, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("act"), b.bind("ctrl")
        qfrc, sensors = b.bind("qfrc_applied"), b.bind("sensordata")
        mujoco.mj_resetDataKeyframe(model, data, 0)

        def reset(qpos=qpos, qvel=qvel, act=act):
            qpos[:] = data.qpos
            qvel[:] = 0.0
            act[:] = 0.0

        reset()
        t = time.perf_counter()
        for _ in range(steps):
            b.step()
        bare = (time.perf_counter() - t) / (steps * n)
        reset()
        ks = np.linspace(8.0, 24.0, n)
        a1 = a2 = 2.0
        beta, dt = 10.0, model.opt.timestep
        phi, integral, e20 = np.ones(n), np.zeros(n), None
        t = time.perf_counter()
        for k in range(steps):
            tk = k * dt
            q, qdot = sensors[:, 0], sensors[:, 1]
            w = 2 * math.pi / 4.0
            qd, qd_dot = 0.5 + 0.3 * math.sin(w * tk), 0.3 * w * math.cos(w * tk)
            e = qd - q
            e2 = (qd_dot - qdot) + a1 * e
            if e20 is None:
                e20 = e2.copy()
            integral += dt * ((ks + 1.0) * a2 * e2 + beta * np.sign(e2))
            u = (ks + 1.0) * (e2 - e20) + integral
            delivered = np.round(np.clip(u, 0.0, 100.0) / 0.1) * 0.1
            ctrl[:, 1] = np.clip((delivered - 20.0) / 60.0, 0.0, 1.0)
            x = act[:, 0]
            phi += dt * ((0.2 - phi) * x / 20.0 + (1.0 - phi) * (1.0 - x) / 40.0)
            fl = np.exp(-((q - 0.5) ** 2) / 0.45)
            fv = np.clip(1.0 - 0.1 * qdot, 0.5, 1.5)
            ctrl[:, 0] = 300.0 * x * phi * fl * fv
            qfrc[:, 0] = -(np.exp(-3.0 * q) - np.exp(-3.0 * (1.8 - q))) - 0.5 * qdot
            b.step()
        full = (time.perf_counter() - t) / (steps * n)
        out[f"batch{n}"] = full
        print(
            f"  Batch, {n:4d} sims: bare {bare * 1e6:5.2f} us, "
            f"with the vectorised FES arithmetic {full * 1e6:5.2f} us "
            f"per sim-step ({loop / full:4.2f}x the trial loop on one core)"
        )
    a = np.random.default_rng(0).uniform(-20.0, 5.0, 100_000)
    differ = int(np.sum(np.exp(a) != np.array([math.exp(v) for v in a])))
    print(
        f"  np.exp vs math.exp on 100000 values in [-20, 5]: {differ} differ "
        "(the trial loop's kernels use math.exp)"
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=64)
    ap.add_argument("--duration", type=float, default=2.5)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--backends", default=",".join(b[0] for b in BACKENDS))
    ap.add_argument("--batch", action="store_true", help="also measure mujoco.batch.Batch")
    ap.add_argument("--batch-only", action="store_true")
    ap.add_argument(
        "--cli", action="store_true", help="also time `fesmj sweep` end to end per backend"
    )
    args = ap.parse_args()
    if load() > (os.cpu_count() or 1):
        print(
            f"note: load average {load():.1f} on {os.cpu_count()} CPUs: other work shares the "
            "cores, and the kernel shares CPU time between sessions (autogroup), so parallel "
            "figures are not meaningful now"
        )
    if not args.batch_only:
        sweep_scaling(args.trials, args.duration, args.rounds, args.backends.split(","))
        cold_start(args.duration)
        if args.cli:
            cli_runs(args.trials, args.duration, args.rounds)
    if args.batch or args.batch_only:
        batch_measurement([64, 256], 1.0, 2)


if __name__ == "__main__":
    main()
