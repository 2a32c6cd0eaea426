"""What a run of a scenario is asked to do (:class:`RunOptions`): the command line's options, or a
script's; every field checked when it is made (a typed :class:`~fesmj.errors.ParameterError`
naming it and its range)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fesmj.engine.compiled import LOOPS
from fesmj.errors import ParameterError
from fesmj.experiment.executors import BACKENDS
from fesmj.experiment.runs import check_name
from fesmj.experiment.trial import MAX_DURATION
from fesmj.view.viewer import parse_bind

RERUN_MODES = ("spawn", "save", "web", "none", "auto")


@dataclass(frozen=True)
class RunOptions:
    """What the user asked for on the command line (or from a script). ``controller``: one
    controller name, several (``"rise,pd"`` or a sequence, each run on the same participants and
    protocol and reported in one table), or None for the scenario's own; ``name``: the run's
    folder (:mod:`fesmj.experiment.runs`)."""

    controller: str | None = None  # "rise" | "rise,pd" (a sequence is joined) | None
    duration: float | None = None
    participants: tuple[str, ...] | None = None  # None: the scenario's own list
    seed: int = 0
    out: Path = Path("out")
    rerun: str = "none"  # spawn | save | web | none | auto
    rerun_path: Path | None = None
    progress: bool = True
    executor: str = "process"  # serial | process | ray
    workers: int | None = None
    address: str | None = None
    values: tuple[tuple[str, Any], ...] = ()  # (address, value) applied to every trial (sweeps)
    #: record.csv beside record.parquet: True always, False never (the default: the Parquet file
    #: holds the same values exactly, and the text cost more time than the simulation), None for
    #: trials of up to CSV_MAX_ROWS rows (:meth:`fesmj.engine.record.TrialRecord.save`)
    csv: bool | None = False
    figures: bool = True  # PNG figures of the trials and of the tables beside the paper's
    bind: str = "127.0.0.1"  # address the Rerun web viewer's servers listen on
    loop: str | None = (
        None  # auto | python | compiled: the step loop of every trial (None: $FESMJ_LOOP or auto)
    )
    fail_fast: bool = False  # a failed trial stops the run (the rest not run) instead of going on
    #: the run's folder name, OUT/<scenario>/<name>/ (a run of that name is written over); None: a
    #: UTC time stamp plus the controllers and participants (:func:`fesmj.experiment.runs.run_id`)
    name: str | None = None

    def __post_init__(self) -> None:
        """Check every field (a typed :class:`~fesmj.errors.ParameterError` naming it and its
        range)."""
        if isinstance(self.controller, (list, tuple)):
            object.__setattr__(self, "controller", ",".join(map(str, self.controller)))
        if self.controller is not None:
            controller_list(self.controller)
        check_name(self.name)
        if self.duration is not None:
            d = self.duration
            if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 < d <= MAX_DURATION:
                raise ParameterError(
                    "duration", d, f"seconds in (0, {MAX_DURATION:g}], or None for the paper's"
                )
        if self.participants is not None:
            if isinstance(self.participants, str) or not all(
                isinstance(p, str) and p for p in self.participants
            ):
                raise ParameterError(
                    "participants", self.participants, "a sequence of participant names"
                )
            object.__setattr__(self, "participants", tuple(self.participants))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")
        if not isinstance(self.out, (str, Path)) or not str(self.out) or Path(self.out).is_file():
            raise ParameterError("out", str(self.out), "a folder path (not a file, not empty)")
        object.__setattr__(self, "out", Path(self.out))
        if self.rerun not in RERUN_MODES:
            raise ParameterError("rerun", self.rerun, " | ".join(RERUN_MODES))
        if self.rerun_path is not None:
            object.__setattr__(self, "rerun_path", Path(self.rerun_path))
            if self.rerun != "save" or self.rerun_path.suffix != ".rrd":
                raise ParameterError(
                    "rerun_path",
                    str(self.rerun_path),
                    "a file path ending in .rrd, with rerun='save'",
                )
        if self.executor not in BACKENDS:
            raise ParameterError("executor", self.executor, " | ".join(BACKENDS))
        if self.workers is not None and (
            isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1
        ):
            raise ParameterError(
                "workers", self.workers, "an integer >= 1, or None for the machine's cores"
            )
        if self.csv not in (None, True, False):
            raise ParameterError(
                "csv", self.csv, "True (always), False (never) or None (short trials only)"
            )
        parse_bind(self.bind, "bind")  # an address this machine can listen on, before any work
        if self.loop is not None and self.loop not in LOOPS:
            raise ParameterError("loop", self.loop, " | ".join(LOOPS))


def controller_list(text: str) -> tuple[str, ...]:
    """``"rise,pd"`` -> ``("rise", "pd")``: the controllers of a ``--controller`` (each once, none
    empty); a :class:`~fesmj.errors.ParameterError` on ``controller`` otherwise."""
    names = tuple(n.strip() for n in text.split(",")) if isinstance(text, str) else ()
    if not names or not all(names) or len(set(names)) != len(names):
        raise ParameterError(
            "controller",
            text,
            "a controller name (fesmj list) or several, comma-separated, each once "
            "(e.g. rise,pd), or None for the default",
        )
    return names
