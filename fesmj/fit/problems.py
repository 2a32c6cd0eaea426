"""Calibration targets and their residuals (:mod:`fesmj.fit.calibrate`): metric targets of a
scenario (:class:`MetricTarget`, :class:`MetricProblem`) and recorded trials replayed open loop
(:class:`RecordTarget`, :func:`load_record`, :func:`replay_spec`, :class:`RecordProblem`). A problem
gives, for one parameter point, the executor items to run (``items``), the module-level ``worker``
that runs one item in an executor's process, the simulated values from the workers' outputs
(``simulated``), the weighted residuals ``(simulated - target) / sd`` and the report rows."""

from __future__ import annotations

import contextlib
import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.errors import ParameterError, RecordError, UnknownNameError
from fesmj.experiment.scenario import Task
from fesmj.experiment.trial import Chain, TrialSpec, run_chain, run_trial


def finite_number(name: str, value: Any) -> float:
    """``value`` as a finite float, else a :class:`ParameterError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not math.isfinite(v):
        raise ParameterError(name, value, "a finite number")
    return v


def parse_number(name: str, text: str) -> float:
    return finite_number(name, text.strip() if isinstance(text, str) else text)


def _positive(name: str, value: Any) -> float:
    v = finite_number(name, value)
    if not v > 0:
        raise ParameterError(name, value, "> 0")
    return v


@dataclass(frozen=True)
class MetricTarget:
    """A metric the protocol should reproduce: ``row`` (a summary row or a trial name), ``metric``,
    ``value`` (its units, read from the metric's name: ``_ms``, ``_deg``, ...), ``sd`` (the
    residual's scale, same units)."""

    row: str
    metric: str
    value: float
    sd: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite_number(f"--target {self.key}", self.value))
        sd = finite_number(f"--target {self.key} SD", self.sd)
        if not sd > 0:
            raise ParameterError(
                f"--target {self.key} SD", sd, "> 0 (the residual's scale, in the metric's units)"
            )
        object.__setattr__(self, "sd", sd)

    @property
    def key(self) -> str:
        return f"{self.row}/{self.metric}"

    @property
    def unit(self) -> str:
        return metric_unit(self.metric)

    @classmethod
    def parse(cls, text: str) -> MetricTarget:
        """``"S1/biceps/single/measured_emd_ms=118"`` or ``"...=118+-11"`` (the metric is the last
        ``/`` part)."""
        key, sep, value = str(text).partition("=")
        row, slash, metric = key.rpartition("/")
        if not sep or not slash or not row or not metric or not value:
            raise ParameterError(
                "--target",
                text,
                "ROW/METRIC=VALUE[+-SD], e.g. S1/biceps/single/measured_emd_ms=118",
            )
        mean, pm, sd = value.partition("+-")
        return cls(
            row.strip(),
            metric.strip(),
            parse_number(f"--target {key}", mean),
            parse_number(f"--target {key} SD", sd) if pm else 1.0,
        )


@dataclass(frozen=True)
class RecordTarget:
    """A recorded trial: ``time`` (s), ``stimulation`` (channel -> command per sample), ``signals``
    (column -> recorded values), ``sd`` (residual scale per signal, its units), ``path`` (for the
    report)."""

    time: np.ndarray
    stimulation: Mapping[str, np.ndarray]
    signals: Mapping[str, np.ndarray]
    sd: float = 1.0
    path: str = ""


def metric_unit(name: str) -> str:
    """The unit a metric's name ends with (``rmse_deg`` -> ``deg``), else ``""``."""
    for suffix, unit in (
        ("_ms", "ms"),
        ("_deg", "deg"),
        ("_rad", "rad"),
        ("_s", "s"),
        ("_nm", "N m"),
        ("_Nm", "N m"),
        ("_mA", "mA"),
        ("_us", "us"),
        ("_per_s", "1/s"),
        ("_n", "N"),
        ("_N", "N"),
    ):
        if name.endswith(suffix):
            return "1/s" if name.endswith("_per_s") else unit
    return ""


def load_record(
    path: str | Path, channels: Sequence[str], signals: Sequence[str], sd: float = 1.0
) -> RecordTarget:
    """Read a recorded trial (CSV or Parquet; see the module docstring): the ``time`` column, one
    stimulation column per channel and the ``signals``. A missing file or column fails with the
    name of what is missing; times must increase strictly; a file that cannot be read (a corrupt
    Parquet file, a CSV that is not UTF-8) raises :class:`~fesmj.errors.RecordError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("--record", str(path), "an existing CSV or Parquet file")
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        from fesmj.engine.record_checks import reading_parquet

        with reading_parquet(path):  # truncated or corrupt: a RecordError naming the file
            table = pq.read_table(path)
            raw = {n: table.column(n).to_numpy() for n in table.column_names}
    elif path.suffix.lower() == ".csv":
        try:
            with path.open(newline="", encoding="utf-8-sig") as f:  # a BOM (Excel) is fine
                rows = [r for r in csv.reader(f) if r]  # blank lines (e.g. a last newline) skipped
        except UnicodeDecodeError as exc:
            raise RecordError(
                path,
                f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}): "
                "save the CSV as UTF-8",
            ) from None
        except csv.Error as exc:
            raise RecordError(path, f"not a readable CSV file ({exc})") from None
        if not rows:
            raise ParameterError("--record", str(path), "a CSV file with a header row")
        header, body = rows[0], rows[1:]
        if any(len(r) != len(header) for r in body):
            raise ParameterError(
                "--record",
                str(path),
                f"a CSV with {len(header)} values in every row, as its header",
            )
        raw = {n: [r[i] for r in body] for i, n in enumerate(header)}
    else:
        raise ParameterError("--record", str(path), "a file ending in .csv or .parquet")

    def numbers(name: str) -> np.ndarray:  # only the columns used are converted
        try:
            return np.array([math.nan if v in ("", None) else float(v) for v in raw[name]], float)
        except (TypeError, ValueError):
            raise ParameterError(
                f"record {path.name}: column {name}", "non-numeric values", "numbers"
            ) from None

    columns = raw
    where = f"column of record file {path.name}"
    for name in ("time", *signals):
        if name not in columns:
            raise UnknownNameError(where, name, columns)
    stimulation = {}
    for ch in channels:
        found = next((c for c in (f"stim/{ch}/command", f"stim/{ch}", ch) if c in columns), None)
        if found is None:
            raise UnknownNameError(
                f"{where} (stimulation of channel '{ch}': stim/{ch}/command, stim/{ch} or {ch})",
                f"stim/{ch}/command",
                columns,
            )
        stimulation[ch] = numbers(found)
    time = numbers("time")
    if len(time) < 2 or not np.all(np.diff(time) > 0) or not np.all(np.isfinite(time)):
        raise ParameterError(
            f"record {path.name}: time",
            f"{len(time)} samples",
            "two or more finite, strictly increasing times (s)",
        )
    measured = {s: numbers(s) for s in signals}
    for name, values in [*stimulation.items(), *measured.items()]:
        if not np.all(np.isfinite(values)):
            raise ParameterError(
                f"record {path.name}: column {name}",
                "non-finite values",
                "finite numbers in every row",
            )
    return RecordTarget(
        time, stimulation, measured, sd=_positive("--record-sd", sd), path=str(path)
    )


def replay_trains(time: np.ndarray, values: np.ndarray, end: float) -> list[list[float]]:
    """The recorded command as :class:`~fesmj.parts.schedules.Trains` rows: each run of equal
    non-zero samples held from its first sample's time to the next change (the last until
    ``end``)."""
    rows: list[list[float]] = []
    edges = list(time[1:]) + [end]
    for t, t_next, v in zip(time, edges, values, strict=False):
        if v == 0.0:
            continue
        if rows and rows[-1][1] == t and rows[-1][2] == v:
            rows[-1][1] = float(t_next)
        else:
            rows.append([float(t), float(t_next), float(v)])
    return rows


def check_recorded_stimulation(template: TrialSpec, record: RecordTarget) -> None:
    """A :class:`~fesmj.errors.ParameterError` for a recorded command outside ``[0, maximum]`` of
    the template's stimulator (its units): an amplitude or a pulse width is a magnitude (0: no
    pulse), and a session recorded on the device holds only what the device can be set to. A value
    outside is a record in other units (uA for mA) or with another sign convention, which the replay
    would clip without a word."""
    from fesmj.parts.stimulator import Stimulator

    device = Stimulator(**template.stimulator)
    for ch, values in record.stimulation.items():
        bad = values[(values < 0.0) | (values > device.high)]
        if len(bad):
            raise ParameterError(
                f"record {Path(record.path).name}: stimulation of channel '{ch}'",
                float(bad[0]),
                f"{device.units} in [0, {device.high:g}] (the device range of the trial's "
                "stimulator)",
            )


def replay_spec(template: TrialSpec, record: RecordTarget) -> TrialSpec:
    """``template`` with its controllers replaced by an open-loop replay of ``record``'s
    stimulation, no pattern, no metrics, the record's duration (its last time plus one sample);
    everything else (rig, participant, stimulator, spec edits, measurements, events, initial state)
    kept."""
    check_recorded_stimulation(template, record)
    dt = float(np.median(np.diff(record.time)))
    end = float(record.time[-1] + dt)
    commands = {}
    for ch, values in record.stimulation.items():
        rows = replay_trains(record.time, values, end)
        commands[ch] = (
            {"type": "trains", "trains": rows} if rows else {"type": "constant", "value": 0.0}
        )
    return replace(
        template,
        name=f"{template.name}-replay",
        duration=end,
        pattern=None,
        metrics=(),
        controllers=[{"name": "replay", "type": "open-loop", "commands": commands}],
    )


def stimulator_channels(spec: TrialSpec) -> list[str]:
    from fesmj.parts.stimulator import Stimulator

    return list(Stimulator(**spec.stimulator).channels)


# ----------------------------------------------------------- evaluating (in the executor's workers)


def _run_values(values: Mapping[str, Any], spec: TrialSpec):
    return run_trial(spec.with_values(values))


def _evaluate_job(item: tuple[Any, dict[str, Any]]) -> list[tuple[str, dict[str, Any]]]:
    """Worker: one scenario job (spec, chain or task) with ``values``; ``(trial, metrics)`` per
    trial."""
    job, values = item
    if isinstance(job, TrialSpec):
        results = [run_trial(job.with_values(values))]
    elif isinstance(job, Chain):
        results = run_chain(job.with_values(values))
    elif isinstance(job, Task):
        from functools import partial

        results = job.fn(job.item, partial(_run_values, values))
    else:
        raise ParameterError("job", type(job).__name__, "a TrialSpec, Chain or Task")
    return [(r.spec.name, r.metrics) for r in results]


def _evaluate_replay(
    item: tuple[TrialSpec, dict[str, Any], tuple[str, ...], np.ndarray],
) -> dict[str, np.ndarray]:
    """Worker: the replay with ``values``; each signal interpolated at the record's times."""
    spec, values, signals, times = item
    record = run_trial(spec.with_values(values)).record
    assert record is not None  # run_trial returns its record (only executors' workers drop it)
    out = {}
    for s in signals:
        if s not in record.columns:
            raise UnknownNameError("signal of the simulated record", s, record.columns)
        out[s] = np.interp(times, record.time, np.asarray(record[s], float))
    return out


class MetricProblem:
    """Residuals of metric targets: run the scenario's ``jobs`` (only the targets' trials when every
    target names a trial) with the values, read each target from the report's summary (``report``,
    called with the trials' metrics) or from a trial's metrics."""

    def __init__(
        self, jobs: Sequence[Any], targets: Sequence[MetricTarget], report=None, options=None
    ):
        if not targets:
            raise ParameterError("--target", [], "one or more ROW/METRIC=VALUE targets")
        self.targets, self.report, self.options = list(targets), report, options
        names = [n for j in jobs for n in _trial_names(j)]
        if names and all(t.row in names for t in self.targets):
            needed = {t.row for t in self.targets}
            jobs = [j for j in jobs if needed & set(_trial_names(j))]
        self.jobs = list(jobs)
        self.n = len(self.targets)

    def items(self, values: dict[str, Any]) -> list[Any]:
        return [(job, values) for job in self.jobs]

    worker = staticmethod(_evaluate_job)

    def simulated(self, outputs: list[Any]) -> np.ndarray:
        """The targets' simulated values from one point's job outputs."""
        metrics = {trial: m for out in outputs for trial, m in out}
        summary: dict[str, dict[str, Any]] = {}
        if self.report is not None and any(t.row not in metrics for t in self.targets):
            with contextlib.redirect_stdout(io.StringIO()):
                summary = self.report(metrics, self.options).summary
        values = []
        for t in self.targets:
            row = summary.get(t.row, metrics.get(t.row))
            if row is None:
                raise UnknownNameError(
                    "target row (a summary row or a trial)", t.row, [*summary, *metrics]
                )
            if t.metric not in row:
                raise UnknownNameError(
                    f"metric of row '{t.row}'",
                    t.metric,
                    [k for k, v in row.items() if is_number(v)],
                )
            v = row[t.metric]
            values.append(float(v) if is_number(v) else math.nan)
        return np.array(values, float)

    def residuals(self, simulated: np.ndarray) -> np.ndarray:
        return np.array(
            [(s - t.value) / t.sd for s, t in zip(simulated, self.targets, strict=True)]
        )

    def rows(self, simulated: np.ndarray) -> list[dict[str, Any]]:
        return [
            {
                "target": t.key,
                "simulated": float(s),
                "target_value": t.value,
                "residual": float(s - t.value),
                "unit": t.unit,
                "sd": t.sd,
                "weighted_residual": float((s - t.value) / t.sd),
            }
            for s, t in zip(simulated, self.targets, strict=True)
        ]


class RecordProblem:
    """Residuals of a recorded trial: the replay (:func:`replay_spec`) of the record's stimulation,
    the simulated signals minus the recorded ones at the record's times, over ``sd``."""

    def __init__(self, template: TrialSpec, record: RecordTarget):
        self.record = record
        self.spec = replay_spec(template, record)
        self.signals = tuple(record.signals)
        self.n = len(record.time) * len(self.signals)

    def items(self, values: dict[str, Any]) -> list[Any]:
        return [(self.spec, values, self.signals, self.record.time)]

    worker = staticmethod(_evaluate_replay)

    def simulated(self, outputs: list[Any]) -> np.ndarray:
        return np.concatenate([outputs[0][s] for s in self.signals])

    def residuals(self, simulated: np.ndarray) -> np.ndarray:
        recorded = np.concatenate([self.record.signals[s] for s in self.signals])
        return (simulated - recorded) / self.record.sd

    def rows(self, simulated: np.ndarray) -> list[dict[str, Any]]:
        out, m = [], len(self.record.time)
        for i, s in enumerate(self.signals):
            err = simulated[i * m : (i + 1) * m] - self.record.signals[s]
            out.append(
                {
                    "target": f"{Path(self.record.path).name or 'record'}:{s}",
                    "samples": m,
                    "rms_error": float(np.sqrt(np.mean(err**2))),
                    "max_abs_error": float(np.max(np.abs(err))),
                    "mean_error": float(np.mean(err)),
                    "unit": _column_unit(s),
                    "sd": self.record.sd,
                }
            )
        return out


def _column_unit(column: str) -> str:
    last = column.rsplit("/", 1)[-1]
    return {
        "angle": "rad",
        "velocity": "rad/s",
        "actuator_torque": "N m",
        "passive_torque": "N m",
        "force": "N",
        "delivered": "",
        "command": "",
    }.get(last, "")


def _trial_names(job: Any) -> list[str]:
    if isinstance(job, TrialSpec):
        return [job.name]
    if isinstance(job, Chain):
        return [s.name for s in job.specs]
    return []


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
