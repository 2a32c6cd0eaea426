"""Typed errors and the argument checks that raise them.

Every check names the parameter and the allowed range, so a bad value fails at
construction time with a message a researcher can act on, never deep inside a trial.
"""

from __future__ import annotations

import math
import os
import traceback
from collections.abc import Iterable, Mapping


class FesmjError(Exception):
    """Base class of every error fesmj raises on purpose.

    Picklable with its fields (an error raised in a worker process reaches the main process whole;
    the default ``Exception`` pickling would call ``__init__`` with the message alone)."""

    def __reduce__(self):
        return _rebuild, (type(self), self.args, self.__dict__)

    def __str__(self) -> str:  # the message as a terminal shows it: control characters escaped
        return printable(super().__str__())


def _rebuild(cls: type[FesmjError], args: tuple, fields: dict) -> FesmjError:
    error = cls.__new__(cls)
    error.args = args
    error.__dict__.update(fields)
    return error


class ParameterError(FesmjError, ValueError):
    """A parameter is outside its allowed range (or not a finite number)."""

    def __init__(self, name: str, value: object, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"parameter '{name}' = {value!r} is invalid; allowed: {allowed}")


class UnknownNameError(FesmjError, KeyError):
    """A scenario, controller, model, participant or element name does not exist."""

    def __init__(self, kind: str, name: str, choices: Iterable[str], note: str = ""):
        self.kind, self.name, self.choices = kind, name, sorted(choices)
        super().__init__(
            f"unknown {kind} '{name}'; choose one of: {', '.join(self.choices) or '(none)'}"
            + (f"; {note}" if note else "")
        )

    def __str__(self) -> str:  # KeyError would quote the whole message
        return printable(self.args[0])


class ModelFileError(FesmjError, FileNotFoundError):
    """An MJCF or participant file is missing or does not compile."""


class ControllerOutputError(FesmjError, ValueError):
    """A controller (or a stimulation pattern) produced an output that cannot be applied: the wrong
    number of values, a value that is not a real number, or a non-finite one. The message names the
    controller, the output and the simulated time; the same fields are attributes."""

    def __init__(
        self,
        message: str,
        controller: str | None = None,
        output: str | None = None,
        time: float | None = None,
    ):
        self.controller, self.output, self.time = controller, output, time
        super().__init__(message)


class CalibrationError(FesmjError, RuntimeError):
    """A calibration cannot proceed (e.g. a target's simulated value is not a number at the
    start)."""


class ComponentError(FesmjError, RuntimeError):
    """A component of the trial (a muscle stage, a controller's law, a measurement model, an event,
    a pattern) raised while the simulation stepped. ``part`` names it (``muscle/quadriceps/pool0.
    fatigue``, ``controller/pd``, or the function that raised when it is none of the trial's parts),
    ``time`` is the simulated time of the step (s); the original exception is the ``__cause__``."""

    def __init__(self, part: str, time: float, error: BaseException):
        self.part, self.time, self.error = part, time, error
        super().__init__(f"{part} raised {type(error).__name__}: {error} at t = {time:.4f} s")


def culprit(exc: BaseException, parts: Mapping[str, object]) -> str:
    """Which part raised ``exc``: the innermost frame of its traceback whose ``self`` is one of
    ``parts`` (name -> object; its name and class), else the function that raised (``name
    (file:line)``)."""
    names = {id(v): k for k, v in parts.items()}
    frames = list(traceback.walk_tb(exc.__traceback__))
    for frame, _ in reversed(frames):
        owner = frame.f_locals.get("self")
        if owner is not None and id(owner) in names:
            return f"{names[id(owner)]} ({type(owner).__name__})"
    frame, line = frames[-1]
    return f"{frame.f_code.co_name} ({os.path.basename(frame.f_code.co_filename)}:{line})"


class SimulationDivergedError(FesmjError, RuntimeError):
    """The simulation produced non-finite values or MuJoCo warnings; the trial was stopped.

    ``time`` is the simulated time of the first bad sample, ``state`` the recorded
    signals at that sample (and ``last_good`` the ones before it, when there is one).
    """

    def __init__(
        self,
        reason: str,
        time: float,
        state: Mapping[str, float],
        last_good: Mapping[str, float] | None = None,
    ):
        self.reason, self.time, self.state, self.last_good = reason, time, dict(state), last_good
        shown = ", ".join(f"{k}={v:.6g}" for k, v in list(self.state.items())[:12])
        super().__init__(f"simulation diverged at t = {time:.4f} s: {reason}; state: {shown}")

    @classmethod
    def non_finite(cls, block, names) -> SimulationDivergedError:
        """The error for a recorded ``block`` (rows x ``names``) holding non-finite values: at its
        first bad row, naming the first columns that went bad (in record order, i.e. upstream
        first)."""
        bad = next(i for i, row in enumerate(block) if not all(math.isfinite(v) for v in row))
        first = [n for n, v in zip(names, block[bad], strict=True) if not math.isfinite(v)]
        last = dict(zip(names, block[bad - 1], strict=True)) if bad > 0 else None
        return cls(
            f"non-finite values, first in {', '.join(first[:3])}{' ...' if len(first) > 3 else ''}",
            float(block[bad][0]),
            dict(zip(names, block[bad], strict=True)),
            last,
        )


# ---------------------------------------------------------------- checks


def finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise if it is not a finite real number. A text (``"30"``)
    or a bool (``true`` in a TOML file) is not a number here, though ``float`` would take it: it is
    a mistake in a data file or a call, not a value to convert."""
    if isinstance(value, (bool, str, bytes, bytearray)):
        raise ParameterError(name, value, "a finite real number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite real number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite real number")
    return v


def positive(name: str, value: float) -> float:
    v = finite(name, value)
    if v <= 0.0:
        raise ParameterError(name, value, "> 0")
    return v


def non_negative(name: str, value: float) -> float:
    v = finite(name, value)
    if v < 0.0:
        raise ParameterError(name, value, ">= 0")
    return v


def in_range(name: str, value: float, low: float, high: float) -> float:
    v = finite(name, value)
    if not low <= v <= high:
        raise ParameterError(name, value, f"[{low}, {high}]")
    return v


def whole_multiple(name: str, value: float, unit: float, unit_name: str) -> int:
    """Return ``value / unit`` as an int >= 1, or raise if it is not a whole multiple."""
    v = positive(name, value)
    n = round(v / unit)
    if n < 1 or abs(n * unit - v) > 1e-9 * max(1.0, v):
        raise ParameterError(name, value, f"a whole multiple (>= 1) of the {unit_name} {unit:g} s")
    return n


# ---------------------------------------------------------------- records and output folders


class RecordError(FesmjError, ValueError):
    """A saved record (or a recorded trial given to ``calibrate --record``) cannot be read:
    ``path`` names the file or folder, ``problem`` what is wrong with it (missing, empty, truncated,
    not UTF-8, a key or column missing) and what a whole record holds."""

    def __init__(self, path: object, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"record {self.path}: {problem}")


class RunNotFoundError(FesmjError, FileNotFoundError):
    """A path given as a run (``fesmj compare``, a reader of runs) holds no run: ``path`` and what
    was looked for (a ``metrics.json`` there, or a ``latest`` pointing at a run folder that has
    one)."""

    def __init__(self, path: object, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"run {self.path}: {problem}")


class MixedScenariosError(FesmjError, ValueError):
    """Runs of different scenarios were given to be compared side by side: names the first two
    scenarios and a run of each."""

    def __init__(self, first: str, first_run: object, second: str, second_run: object):
        self.first, self.second = first, second
        self.first_run, self.second_run = str(first_run), str(second_run)
        super().__init__(
            f"runs of different scenarios cannot be compared: {self.first_run} is '{first}', "
            f"{self.second_run} is '{second}'; give runs of one scenario"
        )


class RecordColumnError(RecordError, KeyError):
    """A record has no column of that name (a ``KeyError`` too, so ``name in record.columns`` and
    ``record.columns.get(name)`` work as for any mapping); the message lists the columns."""

    def __init__(self, path: object, name: str, columns: Iterable[str]):
        self.name, self.columns = name, list(columns)
        shown = ", ".join(self.columns[:20]) + (" ..." if len(self.columns) > 20 else "")
        super().__init__(path, f"no column '{name}'; its columns: {shown or '(none)'}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return self.args[0]


class OutputLockedError(FesmjError, RuntimeError):
    """Another run is writing into this output folder (it holds the folder's lock file): ``folder``
    and the holder's ``pid`` (None when it has not written it yet). Two runs writing into one folder
    would mix their records; wait for it, or give another ``--out``."""

    def __init__(self, folder: object, pid: int | None, lock: object):
        self.folder, self.pid, self.lock = str(folder), pid, str(lock)
        holder = f"PID {pid}" if pid is not None else "a process that has not written its PID yet"
        super().__init__(
            f"output folder {self.folder} is in use by another fesmj run ({holder}, holding "
            f"{self.lock}); wait for it to end or choose another --out"
        )


class OutputWriteError(FesmjError, OSError):
    """A file of the output could not be written: ``path``, ``reason`` (the system's message, e.g.
    no space left on device, or why fesmj refused: a symbolic link where a file or folder of the
    output belongs) and ``free`` (bytes free on its filesystem, when known). What was recorded
    before is kept as a partial record where it could be closed, else removed."""

    def __init__(self, path: object, reason: str, free: int | None = None):
        self.path, self.reason, self.free = str(path), reason, free
        space = "" if free is None else f"; {free / 1e6:.1f} MB free on its filesystem"
        super().__init__(f"cannot write {self.path}: {reason}{space}")

    def __str__(self) -> str:  # OSError would format its own fields
        return self.args[0]


# ---------------------------------------------------------------- messages and failed states


def printable(text: object) -> str:
    """``text`` with every character that is not printable written as its Python escape
    (``\\x1b``, ``\\n``, ``\\u202e``): control characters (Unicode category Cc: terminal escape
    sequences, carriage returns, newlines), format characters (Cf: right-to-left overrides,
    zero-width characters) and separators other than the space. Every fesmj error's message goes
    through it (:meth:`FesmjError.__str__`), so a name or a path taken from a file or a command
    line cannot recolour the terminal, forge a line of output or show its text reversed; printable
    text, accents and symbols included, is unchanged."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)


class SimulationFailedError(FesmjError, RuntimeError):
    """A :class:`~fesmj.engine.simulation.Simulation` whose last step raised (a component, a
    controller's output, a divergence) was asked to step again: its state is the one the failure
    left (half a step, non-finite values), so it refuses until :meth:`reset` (or ``restore`` of a
    snapshot) gives it a consistent one. ``cause`` is the failure's message, ``time`` its
    simulated time (s)."""

    def __init__(self, cause: str, time: float):
        self.cause, self.time = cause, time
        super().__init__(
            f"this simulation failed at t = {time:.4f} s ({cause}); call reset() (or restore() a "
            "snapshot) before running it again"
        )


class WorkerLostError(FesmjError, RuntimeError):
    """A worker process ended while it ran a trial (``kill -9``, a crash in a C extension, the
    kernel's out-of-memory killer): that trial failed; the run's other trials are not affected.
    ``pid`` (None when unknown) and ``how`` (e.g. "killed by SIGKILL") are attributes."""

    def __init__(self, pid: int | None, how: str):
        self.pid, self.how = pid, how
        who = f"worker process {pid}" if pid is not None else "a worker process"
        super().__init__(f"{who} {how} while it ran this trial")


class TrialsFailedError(FesmjError, RuntimeError):
    """Some trials of a multi-trial run or sweep failed (raised, or lost their worker); the
    others' results are written, with ``failed`` (trial -> cause) and ``not_run`` (trials never
    started, after ``--fail-fast``). The command line exits with :attr:`exit_status`."""

    exit_status = 3

    def __init__(self, what: str, failed: Mapping[str, str], not_run: Iterable[str], where: str):
        self.what, self.failed, self.not_run, self.where = what, dict(failed), list(not_run), where
        first = next(iter(self.failed.items()), ("?", "?"))
        more = f" (and {len(self.failed) - 1} more)" if len(self.failed) > 1 else ""
        skipped = f"; {len(self.not_run)} not run" if self.not_run else ""
        super().__init__(
            f"{what}: {len(self.failed)} trial{'s' if len(self.failed) != 1 else ''} failed, "
            f"first {first[0]}: {first[1]}{more}{skipped}; what finished is in {where}"
        )


class WorkLimitError(FesmjError, ValueError):
    """A run asks for more work than the limit (e.g. a sweep's grid of millions of trials, caught
    before its specs are built): names what, how much, the limit and the flag that raises it."""

    def __init__(self, what: str, amount: str, limit: str, flag: str):
        self.what, self.amount, self.limit, self.flag = what, amount, limit, flag
        super().__init__(f"{what}: {amount} is more than the limit {limit}; raise it with {flag}")


class DeviceError(FesmjError, RuntimeError):
    """A stimulator device (or the virtual one) misbehaved: a malformed packet, a lost
    acknowledgement, a stop that was not confirmed (:mod:`fesmj.device`)."""


class SafetyStop(DeviceError):
    """Stimulation was stopped by a safety rule (:mod:`fesmj.device.safety`); ``reason`` names the
    rule (``"exception"``, ``"signal"``, ``"deadline"``, ``"sensor"``, ``"acknowledgement"``,
    ``"end"``) and ``detail`` says what happened."""

    def __init__(self, reason: str, detail: str):
        self.reason, self.detail = reason, detail
        super().__init__(f"stimulation stopped ({reason}): {detail}")
