"""``fesmj warm SCENARIO``: compile every trial structure of a scenario into the compiled loop's
cache (``FESMJ_COMPILED_CACHE``, default ``~/.cache/fesmj/compiled``) without running the trials,
so that the first trial of each structure starts at once on this machine later (a cluster's nodes
warmed before a sweep, a container image built with its cache).

A structure (which parts, how many, how they connect: :mod:`fesmj.engine.compiled_source`) is
compiled by numba once per machine (seconds: ``benchmarks/bench_loop.py --compile-cost``) and loaded
from the cache after that (tens of ms). Warming builds each trial's simulation, skips the
structures already seen in this run, and steps each new one for :data:`STEPS_SECONDS` of simulated
time in memory, which compiles it (or loads it, when the cache has it already). Trial specs and
chains are known before they run; a :class:`~fesmj.experiment.scenario.Task` (a protocol whose
later trials depend on fits of earlier ones) is run with every trial cut to
:data:`STEPS_SECONDS`, and its trials after a fit that such a short trial cannot feed are not
reached (they compile on their first run).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import IO, Any

from fesmj.experiment.scenario import RunOptions, Scenario, Task
from fesmj.experiment.trial import Chain, TrialSpec, build_simulation, run_trial

STEPS_SECONDS = 0.02  #: s of simulated time each new structure is stepped (at least 4 steps)


@dataclass
class Warmed:
    """What :func:`warm` did: ``structures`` (block digest -> ``"compiled"`` / ``"cached"``, with
    seconds), trials ``seen``, trials in the ``python`` loop, ``unreached`` tasks' notes."""

    structures: dict[str, tuple[str, float]] = field(default_factory=dict)
    seen: int = 0
    python: list[str] = field(default_factory=list)
    unreached: list[str] = field(default_factory=list)


def warm_spec(spec: TrialSpec, warmed: Warmed, out: IO[str] | None = None) -> None:
    """Compile (or load) ``spec``'s block unless its structure was warmed already."""
    warmed.seen += 1
    sim = build_simulation(spec)
    loop = sim._compiled
    if loop is None:
        warmed.python.append(spec.name)
        return
    digest = loop.layout.digest
    if digest in warmed.structures:
        return
    t0 = time.perf_counter()
    loop.compile()  # the block's module (numba compiles, or loads, at its first call)
    misses = sum(loop.block.stats.cache_misses.values())
    sim.run(max(STEPS_SECONDS, 4 * sim.model.opt.timestep))
    how = "compiled" if sum(loop.block.stats.cache_misses.values()) > misses else "cached"
    warmed.structures[digest] = (how, time.perf_counter() - t0)
    if out is not None:
        print(
            f"warm: {spec.name}: block_{digest} {how} in {time.perf_counter() - t0:.2f} s",
            file=out,
            flush=True,
        )


@contextmanager
def _quiet() -> Iterator[None]:
    logger = logging.getLogger("fesmj")
    disabled, logger.disabled = logger.disabled, True  # a short trial's warnings mean nothing
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.disabled = disabled


def warm(scenario: Scenario, options: RunOptions, out: IO[str] | None = None) -> Warmed:
    """Warm every trial structure of ``scenario`` run with ``options`` (module docstring)."""
    warmed = Warmed()

    def runner(spec: TrialSpec) -> Any:
        warm_spec(spec, warmed, out)
        return run_trial(replace(spec, duration=min(spec.duration, STEPS_SECONDS)))

    with _quiet():
        for job in scenario.jobs(options):
            if isinstance(job, TrialSpec):
                warm_spec(job, warmed, out)
            elif isinstance(job, Chain):
                for spec in job.specs:
                    warm_spec(spec, warmed, out)
            elif isinstance(job, Task):
                try:
                    job.fn(job.item, runner)
                except Exception as exc:  # a fit of a 20 ms trial: the task's later trials wait
                    warmed.unreached.append(f"{type(exc).__name__}: {str(exc)[:120]}")
    return warmed


def add_parser(sub) -> None:
    """Add ``warm`` to the ``fesmj`` subcommands ``sub``."""
    p = sub.add_parser(
        "warm",
        help="compile a scenario's trial structures into the compiled loop's cache (no trials run)",
    )
    p.add_argument("scenario", help="scenario name (fesmj list)")
    p.add_argument(
        "--participant",
        action="append",
        metavar="NAME",
        help="warm only this participant's trials (repeatable; default: the scenario's)",
    )
    p.add_argument("--controller", help="controller name (default: the scenario's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``fesmj warm``: print one line per new structure and a summary; exit status 0."""
    from fesmj.errors import UnknownNameError
    from fesmj.experiment import registry

    scenarios = registry.table("scenario")
    if args.scenario not in scenarios:
        raise UnknownNameError("scenario", args.scenario, scenarios)
    options = RunOptions(
        controller=args.controller,
        participants=tuple(args.participant) if args.participant else None,
        rerun="none",
        figures=False,
        progress=False,
    )
    t0 = time.perf_counter()
    warmed = warm(scenarios[args.scenario], options, sys.stdout)
    compiled = sum(how == "compiled" for how, _ in warmed.structures.values())
    print(
        f"warm: {args.scenario}: {len(warmed.structures)} structures for {warmed.seen} trials "
        f"({compiled} compiled, {len(warmed.structures) - compiled} already cached) in "
        f"{time.perf_counter() - t0:.1f} s"
    )
    if warmed.python:
        print(f"warm: {len(warmed.python)} trials run the Python loop (nothing to compile)")
    for note in sorted(set(warmed.unreached)):
        print(
            f"warm: {warmed.unreached.count(note)} tasks stopped at a fit that a "
            f"{STEPS_SECONDS:g} s trial cannot feed ({note}): their later trials' structures, "
            "if new, compile on their first run"
        )
    return 0
