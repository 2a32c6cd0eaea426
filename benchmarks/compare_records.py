"""Records before and after a change: are they bit for bit the same?

    python benchmarks/compare_records.py dump OUT [--seconds S]  # each scenario's first job
    python benchmarks/compare_records.py compare BEFORE AFTER     # exits 1 on any difference

``dump`` runs, for every scenario at its defaults (serial, no viewer), its first job: a trial, a
chain (its first two trials) or a task (its trials), each trial cut to ``--seconds`` (default 8 s;
whole where its metrics or a task's fits need it), and writes every record's columns to
``OUT/<scenario>.npz`` with the metrics beside them in ``OUT/<scenario>.json``. ``compare`` checks
that two dumps hold the same scenarios, the same columns in the same order and the same bytes in
every column (NaN equal to NaN), and that the metrics are equal. Run ``dump`` with the code before
the change (a ``git worktree`` of the old commit installed in its own virtual environment) and
after it, then ``compare``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np


def _api():
    """The scenarios, RunOptions, Task, Chain, TrialSpec, run_chain and run_trial, wherever this
    checkout keeps them."""
    try:
        from fesmj.experiment.registry import table
        from fesmj.experiment.scenario import RunOptions, Task
        from fesmj.experiment.trial import Chain, TrialSpec, run_chain, run_trial

        scenarios = table("scenario")
    except ImportError:  # the flat layout before the layered package (fesmj 0.2)
        old = "fesmj"  # spelled apart so that renaming the modules leaves these names alone
        RunOptions, Task = (
            getattr(importlib.import_module(f"{old}.scenario"), n) for n in ("RunOptions", "Task")
        )
        trial = importlib.import_module(f"{old}.trial")
        Chain, TrialSpec, run_chain, run_trial = (
            getattr(trial, n) for n in ("Chain", "TrialSpec", "run_chain", "run_trial")
        )
        scenarios = importlib.import_module(f"{old}.scenarios").SCENARIOS

    return scenarios, RunOptions, Task, Chain, TrialSpec, run_chain, run_trial


def dump(out: Path, seconds: float) -> None:
    scenarios, RunOptions, Task, Chain, TrialSpec, run_chain, run_trial = _api()
    out.mkdir(parents=True, exist_ok=True)
    results = []

    def run(spec):
        try:
            result = run_trial(replace(spec, duration=min(spec.duration, seconds)))
        except Exception:  # a protocol whose metrics need the whole trial (e.g. its last stimulus)
            result = run_trial(spec)
        results.append(result)
        return result

    for name in sorted(scenarios):
        scenario = scenarios[name]
        job = scenario.jobs(RunOptions(executor="serial", figures=False, progress=False))[0]
        results.clear()
        if isinstance(job, TrialSpec):
            run(job)
        elif isinstance(job, Chain):
            run_chain(replace(job, specs=job.specs[:2]), run)
        elif isinstance(job, Task):
            try:
                job.fn(job.item, run)
            except Exception:  # a task fitting later trials from earlier ones: run it whole
                results.clear()
                job.fn(job.item, lambda spec: results.append(run_trial(spec)) or results[-1])
        arrays, metrics = {}, {}
        for i, result in enumerate(results):
            for column, values in result.record.columns.items():
                arrays[f"{i}:{result.spec.name}:{column}"] = np.asarray(values)
            metrics[f"{i}:{result.spec.name}"] = result.metrics
        np.savez(out / f"{name}.npz", **arrays)
        (out / f"{name}.json").write_text(json.dumps(metrics, sort_keys=True, default=str))
        rows = sum(len(v) for k, v in arrays.items() if k.endswith(":time"))
        print(f"{name}: {len(results)} trial(s), {len(arrays)} columns, {rows} rows", flush=True)


def compare(before: Path, after: Path) -> int:
    names_before = sorted(p.stem for p in before.glob("*.npz"))
    names_after = sorted(p.stem for p in after.glob("*.npz"))
    failures = 0
    if names_before != names_after:
        print(f"scenarios differ: {sorted(set(names_before) ^ set(names_after))}")
        failures += 1
    for name in sorted(set(names_before) & set(names_after)):
        a, b = np.load(before / f"{name}.npz"), np.load(after / f"{name}.npz")
        if list(a.files) != list(b.files):
            differ = sorted(set(a.files) ^ set(b.files))[:8]
            print(f"{name}: columns differ: {differ} (or their order)")
            failures += 1
            continue
        bad = [k for k in a.files if a[k].dtype != b[k].dtype or a[k].tobytes() != b[k].tobytes()]
        metrics_equal = (before / f"{name}.json").read_text() == (
            after / f"{name}.json"
        ).read_text()
        status = "identical" if not bad and metrics_equal else "DIFFERENT"
        print(
            f"{name}: {len(a.files)} columns {status}"
            + (f" (first: {bad[:3]})" if bad else "")
            + ("" if metrics_equal else " (metrics differ)")
        )
        failures += bool(bad) or not metrics_equal
    print(f"{len(names_after)} scenarios, {failures} with differences")
    return 1 if failures else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out", type=Path)
    d.add_argument("--seconds", type=float, default=8.0)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.command == "dump":
        dump(args.out, args.seconds)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
