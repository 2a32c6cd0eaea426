"""Paper 004 (Downey 2015, asynchronous stimulation) on the leg extension machine: what its
scenarios share (``async-fatigue``, ``async-ripple``, ``async-recruitment``, ``async-rise``,
``async-switched``).

Legs: the virtual cohorts of :mod:`fesmj.scenarios.asynchronous.virtual_legs` (``downey-*``
participants): pulse-level quadriceps of six motor-unit pools, each trial configuring the pools'
recruitment for its electrodes and units
(:func:`fesmj.scenarios.asynchronous.multichannel.pool_tables`, the participant override
``muscles.quadriceps.pools``). Stimulation: the RehaStim
(:mod:`fesmj.scenarios.asynchronous.multichannel`), protocols ``A<f>`` / ``C<f>``; every trial takes
one stimulation signal, fanned out to its channels.

Isometric rig (Chs. 2, 3 and 5's recruitment curves, :data:`ISOMETRIC_EDITS`): the unloaded machine
with the knee locked at 90 deg of flexion, the shank hanging: paper 004 section 2.1.2 puts "the
shank in a gravity eliminated position" with the thigh horizontal, which for a seated leg is the
vertical shank (no gravity moment about the knee; the paper gives no angle). The knee torque is read
by a ``jointactuatorfrc`` load cell with 0.1 N m of white noise (:data:`LOAD_CELL`; as
``leg-identification``): the muscle's torque, what a zeroed torque transducer reads.
Tracking rig (Chs. 4, 5): the unloaded machine, knee free, encoder 10 000 counts per revolution.

Metrics (registered): ``async_contractions`` (per-contraction plateau torque, fatigue time and
index, paper 004 section 2.1.6), ``async_ripple`` (section 3.1), ``async_effectiveness`` (section
5.4.5), ``async_srt`` (sections 4.4.6, 5.4.6); each function's docstring states its definitions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import print_table
from fesmj.experiment.trial import TrialSpec
from fesmj.participant import load_participant
from fesmj.scenarios.asynchronous import multichannel as asy
from fesmj.scenarios.asynchronous.virtual_legs import COHORTS, effectiveness
from fesmj.scenarios.leg import fatigue_common as leg

RIG = "leg_extension"
LOAD_CELL = {"load_cell": {"type": "gaussian_noise", "std": 0.1}}
ENCODER = {"knee_angle": {"type": "encoder", "counts_per_rev": 10000}}
ISOMETRIC_EDITS = leg.SPEC_EDITS + [
    ["lock_joint", {"joint": "knee_joint", "name": "isometric_lock"}],
    ["add_joint_torque_sensor", {"joint": "knee_joint", "name": "load_cell"}],
]
FREE_EDITS = leg.SPEC_EDITS
TORQUE = "sensor/load_cell"
UNITS = {"amplitude": "mA", "pulse_width": "us"}
#: paper 004 section 2.1.6: a muscle is fatigued once a contraction falls below 80 % of the first
FATIGUE_CRITERION = 0.8


def legs(cohort: str) -> tuple[str, ...]:
    """The participant names of a cohort of
    :data:`fesmj.scenarios.asynchronous.virtual_legs.COHORTS`."""
    return tuple(stem for stem, _ in COHORTS[cohort].legs())


def label(leg_name: str) -> str:
    """The paper's subject-leg label of a virtual leg (``downey-ab-a-l`` -> ``A-L``)."""
    parts = leg_name.split("-")[2:]
    return "-".join(p.upper() for p in parts)


def pools_override(leg_name: str, p: asy.Protocol, modulation: str, fixed: float) -> dict[str, Any]:
    participant = load_participant(RIG, leg_name)
    return {"muscles.quadriceps.pools": asy.pool_tables(participant, p, modulation, fixed)}


def plots(
    p: asy.Protocol,
    channels: Sequence[str] | None = None,
    tracking: bool = False,
    controller: str = "",
) -> list[dict[str, Any]]:
    """Rerun / figure panels of a trial: torque or angle, delivered stimulation per channel, each
    pool's force and fatigue."""
    pools = ("d1", "d2", "d3", "d4", "o13", "o24")
    chans = list(channels or p.channels)
    first = (
        {
            "title": "knee angle",
            "columns": [f"controller/{controller}/q_d", "sensor/knee_angle"],
            "unit": "deg",
        }
        if tracking
        else {"title": "knee torque", "columns": [TORQUE], "unit": "N m"}
    )
    return [
        first,
        {
            "title": "delivered stimulation",
            "columns": [f"stim/{c}/delivered" for c in chans],
            "unit": "",
        },
        {
            "title": "pool force",
            "columns": [f"muscle/quadriceps/{q}/force" for q in pools],
            "unit": "N",
        },
        {
            "title": "pool fatigue",
            "columns": [f"muscle/quadriceps/{q}/fatigue" for q in pools],
            "unit": "",
        },
    ]


def isometric_trial(
    scenario: str,
    name: str,
    leg_name: str,
    p: asy.Protocol,
    schedule: Mapping[str, Any],
    duration: float,
    *,
    modulation: str = "amplitude",
    fixed: float = asy.REFERENCE_PULSE_WIDTH_US,
    seed: int = 0,
    metrics: Sequence[Mapping[str, Any]] = (),
    channels: Sequence[str] | None = None,
    tags: Mapping[str, Any] | None = None,
) -> TrialSpec:
    """One open-loop trial on the isometric rig: ``schedule`` (a schedule component) is the
    stimulation signal of protocol ``p`` (or of the ``channels`` given, each alone: a recruitment
    curve)."""
    stim = asy.stimulator(p, modulation, fixed)
    pattern = asy.pattern(p)
    if channels is not None:
        stim.update(channels=list(channels), phases=[0.0] * len(channels))
        pattern = {"type": "routing", "routes": {c: asy.SIGNAL for c in channels}}
    ctl = {
        "name": "open-loop",
        "type": "open-loop",
        "commands": {asy.SIGNAL: dict(schedule)},
        "units": UNITS[modulation],
    }
    return TrialSpec(
        name=name,
        scenario=scenario,
        rig=RIG,
        participant=leg_name,
        duration=duration,
        stimulator=stim,
        overrides=pools_override(leg_name, p, modulation, fixed),
        controllers=[ctl],
        pattern=pattern,
        routing=asy.routing(p),
        measurements=LOAD_CELL,
        spec_edits=ISOMETRIC_EDITS,
        seed=seed,
        metrics=list(metrics),
        tags={
            "participant": leg_name,
            "protocol": p.name,
            "title": "leg extension machine, locked",
            "plots": plots(p, channels),
            **(tags or {}),
        },
    )


def trapezoids(
    value: float, n: int, period: float, rise: float, hold: float, fall: float, start: float = 0.0
) -> dict[str, Any]:
    """``n`` trapezoid trains of ``value`` every ``period`` s from ``start`` (a ``trapezoids``
    schedule)."""
    return {
        "type": "trapezoids",
        "trains": [[start + i * period, rise, hold, fall, float(value)] for i in range(n)],
    }


def match_on_grid(f, target: float, step: float, top: float, nearest: bool = True) -> float:
    """The multiple of ``step`` in (0, ``top``] whose increasing ``f`` comes nearest ``target``
    (with ``nearest`` False: the first at which f reaches it), ``top`` if even ``f(top)`` falls
    short; by the Illinois variant of regula falsi from f(0) = 0 (f is close to piecewise linear
    here: a few calls instead of bisection's six)."""
    cache: dict[float, float] = {0.0: 0.0}

    def value(x: float) -> float:
        if x not in cache:
            cache[x] = f(x)
        return cache[x]

    lo, hi = 0.0, top
    if value(hi) < target:
        return hi
    side = 0
    w_lo = w_hi = 1.0
    while hi - lo > step + 1e-9:
        f_lo, f_hi = value(lo) - target, value(hi) - target
        guess = (lo * f_hi * w_hi - hi * f_lo * w_lo) / (f_hi * w_hi - f_lo * w_lo)
        x = min(max(round(guess / step) * step, lo + step), hi - step)
        if value(x) >= target:
            hi, w_hi, w_lo = x, 1.0, (0.5 if side == 1 else 1.0)
            side = 1
        else:
            lo, w_lo, w_hi = x, 1.0, (0.5 if side == -1 else 1.0)
            side = -1
    if nearest and lo > 0.0 and abs(value(lo) - target) < abs(value(hi) - target):
        return lo
    return hi


def bisect_grid(f, grid: Sequence[float]) -> int:
    """The index of the first grid value where the increasing ``f`` reaches 0 (len(grid) if none),
    by bisection (about log2(len(grid)) calls of ``f``)."""
    lo, hi = 0, len(grid)
    while lo < hi:
        mid = (lo + hi) // 2
        if f(grid[mid]) >= 0.0:
            hi = mid
        else:
            lo = mid + 1
    return lo


# ---------------------------------------------------------------- metrics


def window_means(
    t: np.ndarray, x: np.ndarray, windows: Sequence[tuple[float, float]]
) -> np.ndarray:
    return np.array([float(np.mean(x[(t >= a - 1e-9) & (t < b - 1e-9)])) for a, b in windows])


def contractions(
    record,
    sim,
    n: int,
    period: float,
    rise: float,
    hold: float,
    start: float = 0.0,
    criterion: float = FATIGUE_CRITERION,
) -> dict[str, float]:
    """Paper 004 section 2.1.6 on ``n`` trapezoid contractions every ``period`` s: each
    contraction's torque is its mean over the plateau (``rise`` to ``rise + hold`` s after its
    onset); ``fatigue_time_s`` is the time from the first contraction to the first below
    ``criterion`` of the first (multiples of ``period``; ``n period`` when none is: censored, as the
    paper's 300 s, and ``fatigue_time_censored`` 1); ``fatigue_index`` the mean of the last three
    over the first. Also ``first_torque_Nm`` and ``final_torque_Nm``."""
    onsets = [start + i * period for i in range(n)]
    torque = window_means(
        record.time, record[TORQUE], [(a + rise, a + rise + hold) for a in onsets]
    )
    rel = torque / torque[0] if torque[0] > 0 else np.full(n, math.nan)
    below = np.nonzero(rel < criterion)[0]
    return {
        "first_torque_Nm": float(torque[0]),
        "final_torque_Nm": float(torque[-1]),
        "fatigue_time_s": float(below[0] * period) if len(below) else float(n * period),
        "fatigue_time_censored": 0.0 if len(below) else 1.0,
        "fatigue_index": float(np.mean(rel[-3:])),
    }


def ripple(
    record, sim, on: float, rise: float, hold: float, margin: float = 1.0
) -> dict[str, float]:
    """Paper 004 section 3.1's RMS ripple of the hold of one trapezoid train (the paper does not say
    how it separates ripple from the contraction): the torque over the hold less ``margin`` s at
    each end, its least-squares line removed (the slow drift of potentiation and fatigue over the
    hold); ``ripple_percent`` = 100 RMS(residual) / mean torque over the window, ``mean_torque_Nm``
    that mean."""
    t, x = record.time, np.asarray(record[TORQUE], dtype=float)
    m = (t >= on + rise + margin - 1e-9) & (t < on + rise + hold - margin - 1e-9)
    tw, xw = t[m], x[m]
    residual = xw - np.polyval(np.polyfit(tw, xw, 1), tw)
    mean = float(np.mean(xw))
    return {
        "ripple_percent": 100.0 * float(np.sqrt(np.mean(residual**2))) / mean
        if mean > 0
        else math.nan,
        "mean_torque_Nm": mean,
    }


def control_effectiveness(record, sim, channel: str, stop: float = 25.0) -> dict[str, float]:
    """Paper 004 section 5.4.5 on a pulse-width ramp of ``channel``: the ramp up to the first sample
    at ``stop`` N m (or its end), and
    :func:`fesmj.scenarios.asynchronous.virtual_legs.effectiveness` of torque against the delivered
    pulse width (``effectiveness_Nm_per_us``); ``ramp_torque_Nm`` is the torque it ends at."""
    pw, torque = np.asarray(record[f"stim/{channel}/delivered"]), np.asarray(record[TORQUE])
    end = int(np.argmax(torque >= stop)) + 1 if np.any(torque >= stop) else len(torque)
    return {
        "effectiveness_Nm_per_us": effectiveness(pw[:end], torque[:end]),
        "ramp_torque_Nm": float(torque[end - 1]),
    }


def successful_run_time(
    record, sim, controller: str, period: float = 2.0, rise_deg: float = 3.0, start: float = 2.0
) -> dict[str, float]:
    """Paper 004 sections 4.4.6 and 5.4.6: the RMS tracking error over a moving 2-s window; steady
    state begins where it "begins to flatten": with the RMS over consecutive whole periods
    (``period`` s, from ``start``), the end of the first period whose RMS is not below the previous
    one's; the baseline is the previous period's RMS (``baseline_rms_deg``). ``srt_s`` is the time
    from that onset until the moving (trailing 2-s) RMS first exceeds baseline + ``rise_deg``; if it
    never does, the time to the end of the trial, with ``srt_censored`` 1."""
    t, e = (
        record.time,
        np.degrees(np.asarray(record[f"controller/{controller}/error"], dtype=float)),
    )
    dt = float(t[1] - t[0])
    w = round(period / dt)
    c = np.concatenate([[0.0], np.cumsum(e * e)])
    k0 = round(start / dt)
    blocks = [math.sqrt((c[i + w] - c[i]) / w) for i in range(k0, len(e) - w + 1, w)]
    j = next((j for j in range(1, len(blocks)) if blocks[j] >= blocks[j - 1]), len(blocks) - 1)
    baseline = blocks[j - 1] if j > 0 else blocks[0]
    onset_i = k0 + w * j
    moving = np.sqrt(
        np.maximum((c[w:] - c[:-w]) / w, 0.0)
    )  # trailing window ending at sample i + w - 1
    ends = np.arange(w - 1, len(e))
    over = np.nonzero((ends >= onset_i) & (moving > baseline + rise_deg))[0]
    end_t = float(t[ends[over[0]]]) if len(over) else float(t[-1]) + dt
    return {
        "baseline_rms_deg": baseline,
        "onset_s": float(t[min(onset_i, len(t) - 1)]),
        "srt_s": end_t - float(t[min(onset_i, len(t) - 1)]),
        "srt_censored": 0.0 if len(over) else 1.0,
    }


# ---------------------------------------------------------------- tables


def paper_cell(values: Sequence[float] | None, stat: str = "mean") -> str:
    if not values:
        return "-"
    if stat == "median":
        q = np.percentile(values, [25, 50, 75])
        return f"{q[1]:.3g} [{q[0]:.3g}, {q[2]:.3g}]"
    m, s = mean_sd(values)
    return f"{m:.3g} +/- {s:.3g}" if math.isfinite(s) else f"{m:.3g}"


def side_by_side(
    title: str, rows: Sequence[tuple[str, Sequence[float], Sequence[float]]], stat: str = "mean"
) -> str:
    """Print a table of simulated beside published values: each row (label, simulated values over
    the legs run, the paper's values of the same legs: their rows in the participant files),
    summarised alike."""
    head = (
        "",
        f"simulated ({'median [25th, 75th]' if stat == 'median' else 'mean +/- SD'})",
        "paper 004 (same legs)",
    )
    return print_table(
        title, head, [(lab, paper_cell(sim, stat), paper_cell(pap, stat)) for lab, sim, pap in rows]
    )
