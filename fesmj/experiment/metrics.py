"""The papers' metrics, computed from trial records (angles in records are rad; results in deg).

Each function here is one idea used by every scenario that needs it; the ones registered with
:func:`fesmj.experiment.trial.metric` can be named in a :class:`~fesmj.experiment.trial.TrialSpec`'s
``metrics``.
"""

from __future__ import annotations

import math

import numpy as np

from fesmj.engine.record import TrialRecord


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def mean_sd(values) -> tuple[float, float]:
    """Mean and sample standard deviation (nan for a single value), as the papers' tables report
    them."""
    a = np.asarray(values, dtype=float)
    if not a.size:
        return math.nan, math.nan
    return float(a.mean()), (float(a.std(ddof=1)) if len(a) > 1 else math.nan)


def tracking_metrics(
    record: TrialRecord,
    error: str,
    steady_after: float = 4.0,
    stimulation: str | None = None,
    units: str = "mA",
    first: float | None = None,
) -> dict[str, float]:
    """Tracking metrics of papers 002 (Tables II, III), 001 (Tables 2, 3, 5) and 000 (Table II),
    from the error column ``error`` (rad):

    * ``rms_error_deg``: RMS error over the trial;
    * ``max_steady_state_error_deg``: max |error| from ``steady_after`` s on (002's "maximum
      steady-state error", 000's "max SSE");
    * ``steady_state_rms_error_deg``: RMS error from ``steady_after`` on (001's SSRMS, 000's SSE);
    * ``stimulation_rms_<units>``, ``stimulation_peak_<units>``: of the delivered stimulation
      column ``stimulation`` (when given);
    * ``rms_error_first_<first>s_deg``: RMS error before ``first`` s (when given).
    """
    t, e = record.time, np.asarray(record[error], dtype=float)
    steady = t >= steady_after - 1e-9
    out = {
        "rms_error_deg": math.degrees(rms(e)),
        "max_steady_state_error_deg": math.degrees(float(np.max(np.abs(e[steady]))))
        if steady.any()
        else math.nan,
        "steady_state_rms_error_deg": math.degrees(rms(e[steady])),
    }
    if stimulation is not None:
        stim = np.asarray(record[stimulation], dtype=float)
        out[f"stimulation_rms_{units}"] = rms(stim)
        out[f"stimulation_peak_{units}"] = float(np.max(stim)) if stim.size else math.nan
    if first is not None:
        out[f"rms_error_first_{first:g}s_deg"] = math.degrees(rms(e[t < first - 1e-9]))
    return out


def tracking_metric(record: TrialRecord, sim, **params) -> dict[str, float]:
    return tracking_metrics(record, **params)


def stimulator_counts(record: TrialRecord, sim) -> dict[str, float]:
    """How often each limit of the stimulator acted, per channel: ``<channel>_pulses``,
    ``_comfort_limited``, ``_device_limited``, ``_below_minimum`` (counts of pulses)."""
    return {
        f"{c}_{k}": float(v)
        for c, counts in zip(sim.stimulator.channels, sim.stimulator.counts, strict=True)
        for k, v in counts.items()
    }


def steady_value(t: np.ndarray, x: np.ndarray, end: float, window: float) -> float:
    """Mean of ``x`` over the ``window`` seconds before ``end``."""
    w = (t >= end - window - 1e-9) & (t < end - 1e-9)
    return float(np.mean(x[w])) if w.any() else math.nan


def settling_time(
    t: np.ndarray,
    x: np.ndarray,
    start: float,
    band: float,
    end: float | None = None,
    target: float | None = 0.0,
    window: float = 2.0,
) -> float:
    """Time after ``start`` from which ``x`` stays within ``band`` of ``target`` up to ``end`` (the
    last sample when None); ``target=None``: of its own steady value, the mean over the last
    ``window`` seconds before ``end`` (the settling time relative to the final value). 0 if it never
    leaves the band, nan if it never settles."""
    end = float(t[-1]) + (float(t[1] - t[0]) if len(t) > 1 else 0.0) if end is None else end
    w = (t >= start - 1e-9) & (t < end - 1e-9)
    centre = steady_value(t, x, end, window) if target is None else target
    tw, xw = t[w], np.abs(np.asarray(x)[w] - centre)
    outside = np.nonzero(xw > band)[0]
    if not len(outside):
        return 0.0
    last = outside[-1]
    if last + 1 >= len(tw):
        return math.nan
    return float(tw[last + 1] - start)


def oscillation_deg(record, controller: str, above_hz: float = 1.0) -> float:
    """RMS (deg) of the Fourier components above ``above_hz`` of ``controller``'s tracking error:
    the reference and the lag error of tracking it are at 0.25 Hz and its first harmonics; a loop
    oscillating through the EMD and activation lag does so at 1.5-3 Hz. (Parseval: the RMS of the
    components above ``above_hz`` is sqrt(2 sum |E_k|^2) / n over the one-sided spectrum.)"""
    e = np.asarray(record[f"controller/{controller}/error"], dtype=float)
    e = e - e.mean()
    spectrum = np.fft.rfft(e)
    f = np.fft.rfftfreq(len(e), float(record.time[1] - record.time[0]))
    power = np.abs(spectrum[f > above_hz]) ** 2
    return math.degrees(math.sqrt(2.0 * float(power.sum())) / len(e))


def overshoot_deg(record, controller: str, angle: str = "sensor/elbow_angle") -> float:
    """How far (deg) the measured angle goes beyond the reference's range [min q_d, max q_d]."""
    q, qd = record[angle], record[f"controller/{controller}/q_d"]
    return math.degrees(
        max(float(np.max(q)) - float(np.max(qd)), float(np.min(qd)) - float(np.min(q)), 0.0)
    )
