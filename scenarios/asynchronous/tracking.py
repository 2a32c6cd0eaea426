"""What ``async-rise`` (paper 004 Ch. 4) and ``async-switched`` (Ch. 5) share: knee tracking on the
leg extension machine with asynchronous (A16) or conventional (C64) stimulation until tracking
fails.

Legs: the eight tracking legs ``downey-tracking-*``
(:mod:`fesmj.scenarios.asynchronous.virtual_legs`), the unloaded machine (the papers name no load),
knee free, encoder 10 000 counts per revolution, control and physics at 1 kHz. Desired trajectory
(sections 4.4.5, 5.4.6): a sinusoid from 5 to 50 deg with a 2-s period,
``q_d = 27.5 deg - 22.5 deg cos(pi t)``. Stimulation: pulse width modulated by the controller on the
RehaStim, current and frequency fixed (Remark 4.3): A16 (four channels at 16 Hz, interleaved) or
C64.

Gains: each leg's ``[gains.async-rise]`` / ``[gains.switched]``
(``fesmj.scenarios.asynchronous.tuning``): the paper reports none and tuned them per leg and
protocol towards a 5-deg RMS error ("the control gains (other than the general scaling factor k_s)
were the same for both", section 4.4.5 footnote; "targeting 5 degrees of RMS error", section 5.4.6);
here the shape of the gains is common and one scale per leg and protocol is tuned to a 5-deg
baseline.

Metrics: ``async_srt`` (:func:`~.async_common.successful_run_time`: ``srt_s``, ``baseline_rms_deg``,
``onset_s``, ``srt_censored``), the tracking metrics and the stimulator counts. Trial names
``<leg>-<protocol>``; summary rows ``<protocol>`` (median over the legs run) with ``srt_s`` and
``baseline_rms_deg``, each leg's row ``<leg>/<protocol>``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fesmj.experiment.report import Comparison, Report, lower_bound, print_table
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import TrialSpec
from fesmj.participant import load_participant
from fesmj.scenarios.asynchronous import common
from fesmj.scenarios.asynchronous import multichannel as asy

PROTOCOLS = ("C64", "A16")
LOW, HIGH, PERIOD = math.radians(5.0), math.radians(50.0), 2.0
REFERENCE = {"type": "sinusoid", "low": LOW, "high": HIGH, "period": PERIOD}
DURATION = {
    "C64": 150.0,
    "A16": 300.0,
}  #: s: trials end here (an SRT not reached by then is censored)
TUNING_DURATION = 24.0  #: s: tuning trials (the baseline is set within ~10 s)
BASELINE_TARGET = 5.0  #: deg


def gains(leg: str, controller: str) -> dict[str, Any]:
    return load_participant(common.RIG, leg).gains_for(controller)


def controller(
    name: str,
    leg: str,
    protocol: str,
    scale: float | None = None,
    shape: dict[str, float] | None = None,
) -> dict[str, Any]:
    """The tracking controller ``name`` ("async-rise" or "switched") of ``leg`` for ``protocol`` as
    a component; ``scale`` and ``shape`` replace the leg's tuned scale (``ks`` or ``k``) and the
    other gains (tuning)."""
    p = asy.protocol(protocol)
    g = dict(shape) if shape is not None else gains(leg, name)
    base = {
        "name": name,
        "type": name,
        "reference": REFERENCE,
        "channels": list(p.channels),
        "frequency": p.frequency,
    }
    if name == "async-rise":
        ks = g[f"ks_{protocol}"] if scale is None else scale
        return {
            **base,
            "ks": ks,
            "alpha1": g["alpha1"],
            "alpha2": g["alpha2"],
            "beta": g["beta"],
            "nu0": g["nu0"],
            "transition": g["transition"],
        }
    k = g[f"k_{protocol}"] if scale is None else scale
    weights = channel_weights(leg) if p.asynchronous else [1.0]
    return {
        **base,
        "alpha0": g["alpha0"],
        "alpha1": g["alpha1"],
        "k1": [k * w for w in weights],
        "k2": [k * g["k2_of_k1"] * w for w in weights],
        "k3": [g["k3"] * w for w in weights],
    }


def channel_weights(leg: str) -> list[float]:
    """Per-channel gain weights of the switched controller: the inverse of each channel's control
    effectiveness measured in the recruitment test (the leg's Table 5-1 row, which async-recruitment
    reproduces on the virtual leg), normalised to a geometric mean of 1; (5-12) allows one gain set
    per channel, and Omega_i nu_i is then the same for every channel."""
    row = load_participant(common.RIG, leg).paper["table_5_1"]
    inv = [1.0 / row[c] for c in asy.CHANNELS]
    mean = math.exp(float(np.mean(np.log(inv))))
    return [v / mean for v in inv]


def current(leg: str, name: str, protocol: str) -> float:
    """mA: the leg's tuned current for the protocol (``current_mA_<protocol>`` of its gains; the
    rule of section 4.4.5, :mod:`fesmj.scenarios.asynchronous.tuning`). Paper 004 reports the means
    of its own: 65 (A16) and 85 mA (C64) in Ch. 4; 70 mA for both in Ch. 5 (90 mA for subject B's
    conventional stimulation)."""
    return float(gains(leg, name)[f"current_mA_{protocol}"])


def tracking_trial(
    scenario: str,
    name: str,
    leg: str,
    protocol: str,
    duration: float,
    seed: int = 0,
    scale: float | None = None,
    current_mA: float | None = None,
    shape: dict[str, float] | None = None,
) -> TrialSpec:
    """A tracking trial of controller ``name`` on ``leg`` with ``protocol`` (the leg's tuned gains
    and current unless ``scale``, ``current_mA``, ``shape`` are given: tuning)."""
    p = asy.protocol(protocol)
    amps = current(leg, name, protocol) if current_mA is None else current_mA
    metrics = [
        {"type": "async_srt", "controller": name},
        {"type": "tracking", "error": f"controller/{name}/error", "steady_after": 10.0},
        {"type": "stimulator_counts"},
    ]
    return TrialSpec(
        name=f"{leg}-{protocol}",
        scenario=scenario,
        rig=common.RIG,
        participant=leg,
        duration=duration,
        stimulator=asy.stimulator(p, "pulse_width", amps),
        overrides=common.pools_override(leg, p, "pulse_width", amps),
        controllers=[controller(name, leg, protocol, scale, shape)],
        routing=asy.routing(p),
        measurements=common.ENCODER,
        spec_edits=common.FREE_EDITS,
        seed=seed,
        metrics=metrics,
        tags={
            "participant": leg,
            "protocol": protocol,
            "controller": name,
            "current_mA": amps,
            "title": "leg extension machine",
            "plots": common.plots(p, tracking=True, controller=name),
            "mark_metrics": {"tracking lost": ["onset_s", "srt_s"]},
        },
    )


def plan(scenario: str, name: str, options: RunOptions, legs) -> list[TrialSpec]:
    return [
        tracking_trial(scenario, name, leg, p, options.duration or DURATION[p], options.seed)
        for leg in legs
        for p in PROTOCOLS
    ]


def report(
    scenario: str, name: str, tables: tuple[str, str], metrics: dict[str, dict], legs
) -> Report:
    """The SRT and baseline tables beside ``tables`` (the paper's, e.g. ("table_4_1",
    "table_4_2"))."""
    papers = {leg: load_participant(common.RIG, leg).paper for leg in legs}
    out = Report()
    for title, key, table in (
        ("successful run time (s)", "srt_s", tables[0]),
        ("baseline RMS error (deg)", "baseline_rms_deg", tables[1]),
    ):
        rows = [
            (
                p,
                [metrics[f"{leg}-{p}"][key] for leg in legs],
                [papers[leg][table][p] for leg in legs],
            )
            for p in PROTOCOLS
        ]
        out.tables.append(
            common.side_by_side(
                f"\n{scenario} ({len(legs)} legs): {title}, paper 004 Table "
                f"{table[6:].replace('_', '-')}",
                rows,
                stat="median",
            )
        )
        out.comparisons.append(
            Comparison(
                f"{scenario}: {title} (median)",
                key,
                [(p, float(np.median(sim)), float(np.median(pap)), None) for p, sim, pap in rows],
                statistic="median",
                censored=tuple(
                    p
                    for p, sim, _ in rows
                    if key == "srt_s"
                    and lower_bound(
                        sim, [bool(metrics[f"{leg}-{p}"]["srt_censored"]) for leg in legs], "median"
                    )
                ),
            )
        )
    rows = []
    for leg in legs:
        m = {p: metrics[f"{leg}-{p}"] for p in PROTOCOLS}
        rows.append(
            (
                common.label(leg),
                *(
                    f"{m[p]['srt_s']:.1f}{'+' if m[p]['srt_censored'] else ''} / "
                    f"{papers[leg][tables[0]][p]:.1f}"
                    for p in PROTOCOLS
                ),
                *(
                    f"{m[p]['baseline_rms_deg']:.2f} / {papers[leg][tables[1]][p]:.2f}"
                    for p in PROTOCOLS
                ),
                *(f"{m[p]['onset_s']:.0f}" for p in PROTOCOLS),
            )
        )
        for p in PROTOCOLS:
            out.summary[f"{leg}/{p}"] = {
                "srt_s": m[p]["srt_s"],
                "baseline_rms_deg": m[p]["baseline_rms_deg"],
            }
    out.tables.append(
        print_table(
            f"\n{scenario}: per leg, simulated / paper ('+': censored at the trial's end)",
            (
                "leg",
                *(f"SRT {p} (s)" for p in PROTOCOLS),
                *(f"baseline {p} (deg)" for p in PROTOCOLS),
                *(f"onset {p} (s)" for p in PROTOCOLS),
            ),
            rows,
        )
    )
    for p in PROTOCOLS:
        out.summary[p] = {
            k: float(np.median([metrics[f"{leg}-{p}"][k] for leg in legs]))
            for k in ("srt_s", "baseline_rms_deg")
        }
    return out
