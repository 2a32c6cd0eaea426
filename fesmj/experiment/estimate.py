"""About how long a run takes: its simulated seconds times a measured cost per rig.

``wall ~ sum over trials (duration x RIG_COST[rig] + TRIAL_OVERHEAD_S) / workers``, with the
workers no more than the jobs (a chain or a task runs on one worker). :data:`RIG_COST` is wall
seconds per simulated second of one trial on one core, the compiled loop with its block already
compiled (``benchmarks/bench_rig_cost.py --seconds 22 --rounds 2`` on the 2-core development
machine); a first run on a machine compiles each trial structure once (tens of seconds, then
cached). Check against a whole run: the default ``fesmj run leg-fatigue-30s`` (60 trials of 30 s,
Rerun recordings saved, figures drawn) used 57 s of CPU (``time``: user), and the model says
60 x (30 x 0.013 + 0.5) = 53 s on one core, i.e. about 30 s on 2; that machine, shared at a load
average of 13, took 5 min 55 s of wall time for it. The estimate is for cores that are free; the
progress line's time left follows the real pace (:func:`remaining_text`). Trials a
:class:`~fesmj.experiment.scenario.Task` runs have lengths found as they run (fits, "until
tracking fails"): they are counted, not timed. The estimate is approximate by design: the help
and the progress line say "about".
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from fesmj.experiment.trial import Chain, TrialSpec

#: wall seconds per simulated second, one trial on one core (bench_rig_cost.py, see above)
RIG_COST = {"leg_extension": 0.013, "arm_orthosis": 0.015, "split_crank_tricycle": 0.062}
DEFAULT_COST = 0.03  #: a rig not measured (a user's)
TRIAL_OVERHEAD_S = 0.5  #: per trial: building the model, saving the record, the figure


def trial_seconds(spec: TrialSpec) -> float:
    """About how long ``spec`` takes on one core (s)."""
    return spec.duration * RIG_COST.get(spec.rig, DEFAULT_COST) + TRIAL_OVERHEAD_S


def estimate(jobs: Sequence[Any], workers: int | None = None) -> tuple[float, float, int]:
    """``(wall seconds, simulated seconds, trials not timed)`` of ``jobs`` on ``workers``
    processes (default: the machine's cores; never more than the jobs)."""
    wall = simulated = 0.0
    untimed = 0
    for job in jobs:
        specs = job.specs if isinstance(job, Chain) else [job] if isinstance(job, TrialSpec) else []
        if not specs:
            untimed += getattr(job, "n_trials", 1)
        wall += sum(map(trial_seconds, specs))
        simulated += sum(s.duration for s in specs)
    n = max(1, min(workers or os.cpu_count() or 1, len(jobs) or 1))
    return wall / n, simulated, untimed


def duration_text(seconds: float) -> str:
    """``seconds`` said roughly: ``under 10 s``, ``about 40 s``, ``about 3 min``, ``about 2 h``."""
    if seconds < 10:
        return "under 10 s"
    if seconds < 90:
        return f"about {round(seconds, -1):.0f} s"
    if seconds < 5400:
        return f"about {seconds / 60:.0f} min"
    return f"about {seconds / 3600:.1f} h"


def help_line(jobs: Sequence[Any], workers: int | None = None) -> str:
    """What ``run SCENARIO --help`` says of the time at the defaults."""
    wall, simulated, untimed = estimate(jobs, workers)
    n = max(1, min(workers or os.cpu_count() or 1, len(jobs) or 1))
    line = (
        f"{duration_text(wall)} on {n} free core{'s' if n > 1 else ''} ({simulated:g} s "
        "simulated; approximate: a cost per rig measured here, slower on a busy machine)"
    )
    if untimed:
        line += f"; plus {untimed} trials whose length is found as they run, not timed"
    return line


def remaining_text(elapsed: float, done: int, total: int) -> str:
    """The progress line's estimate of the time left: the pace so far times the trials left."""
    if done <= 0 or done >= total:
        return ""
    return f", {duration_text(elapsed / done * (total - done))} left"
