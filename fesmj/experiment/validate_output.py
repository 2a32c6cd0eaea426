"""What ``fesmj validate PARTICIPANT [--rig RIG] [--out DIR]`` prints and writes: the table of
checks (measured, band, pass / fail, source), ``DIR/validation.md``, ``DIR/validation.png`` (one
panel per curve, the band shaded where a band bounds the curve itself) and ``DIR/validation.json``
(strict JSON: ``summary`` row -> metric (unit in its name) -> number, and the checks), each written
atomically. Exit status 0 when every check passes, 1 otherwise."""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

import numpy as np

from fesmj.engine.record import strict_json, write_atomic
from fesmj.experiment.validate import Protocol, Validation, validate
from fesmj.experiment.validate_checks import PASSIVE_BANDS, Check
from fesmj.parts.muscle.twitch import DING_2003, train_response


def _band(c: Check) -> str:
    lo, hi = c.band
    if math.isinf(hi):
        return f">= {lo:.4g}"
    return f"[{lo:.4g}, {hi:.4g}]"


def table_lines(v: Validation) -> list[str]:
    """The checks as text rows: status, name, measured, band, unit, source."""
    width = max(len(c.name) for c in v.checks) if v.checks else 10
    lines = [f"fesmj validate {v.participant} ({v.rig}): {v.elapsed_s:.1f} s"]
    for c in v.checks:
        status = "pass" if c.passed else "FAIL"
        lines.append(
            f"  {status}  {c.name:{width}s}  {c.measured:10.4g} {c.unit:12s} "
            f"{_band(c):22s} {c.source}"
        )
    failed = sum(not c.passed for c in v.checks)
    lines.append(f"{len(v.checks) - failed} of {len(v.checks)} checks pass")
    return lines


def markdown(v: Validation) -> str:
    """The short page: the table of checks and the summary."""
    out = [
        f"# Validation of {v.participant} ({v.rig})",
        "",
        "Measured on the locked rig by `fesmj validate` (fesmj.experiment.validate);",
        f"{sum(c.passed for c in v.checks)} of {len(v.checks)} checks pass "
        "(figure: validation.png).",
        "",
        "| check | measured | unit | band | pass | source |",
        "|---|---|---|---|---|---|",
    ]
    out += [
        f"| {c.name} | {c.measured:.4g} | {c.unit} | {_band(c)} | "
        f"{'yes' if c.passed else '**no**'} | {c.source} |"
        for c in v.checks
    ]
    out += ["", "## Summary", ""]
    for row, metrics in v.summary.items():
        values = ", ".join(f"{k} = {x:.4g}" for k, x in metrics.items())
        out.append(f"- **{row}**: {values}")
    return "\n".join(out) + "\n"


def summary_json(v: Validation) -> str:
    return strict_json(
        {
            "participant": v.participant,
            "rig": v.rig,
            "passed": v.passed,
            "elapsed_s": v.elapsed_s,
            "summary": v.summary,
            "checks": [c.to_dict() for c in v.checks],
        }
    )


#: rad either side of the check angle over which the stiffness band is drawn.
STIFFNESS_SPAN = 0.25


def figure(v: Validation, path: Path) -> Path:
    """One row of panels per muscle (force-frequency, recruitment, fatigue and recovery) and one
    panel per passive joint (elastic moment, the stiffness band as the shaded range of slopes
    through the measured angle, drawn within :data:`STIFFNESS_SPAN` of it: the band bounds the
    slope there, not the curve elsewhere); the force-frequency panel shows Ding et al. (2003)'s
    quadriceps model as a reference curve (the check is the shape, no band)."""
    from fesmj.view.figures import finish, pyplot

    plt = pyplot()
    muscles = [k for k, c in v.curves.items() if "force_frequency" in c]
    joints = [k for k, c in v.curves.items() if "stiffness" in c]
    rows = len(muscles) + (1 if joints else 0)
    fig, axes = plt.subplots(rows, 3, figsize=(12, 2.8 * rows + 0.6), squeeze=False)
    for r, m in enumerate(muscles):
        c = v.curves[m]
        ff = np.asarray(c["force_frequency"]) / max(max(c["force_frequency"]), 1e-12)
        ax = axes[r][0]
        ax.plot(c["frequencies"], ff, "o-", label="measured")
        ding = [train_response(DING_2003, f, duration=3.0, settle=2.0)[0] for f in c["frequencies"]]
        ax.plot(
            c["frequencies"],
            np.asarray(ding) / max(ding),
            "--",
            color="0.5",
            label="Ding et al. 2003 model (reference)",
        )
        ax.set(title=f"{m}: force-frequency", xlabel="Hz", ylabel="torque / max", ylim=(0, 1.1))
        ax.legend(fontsize=7)
        rec = np.asarray(c["recruitment"]) / max(max(c["recruitment"]), 1e-12)
        ax = axes[r][1]
        ax.plot(c["levels"], rec, "o-")
        lo, hi = c["levels"][0], c["levels"][-1]
        ax.axvspan(lo, c["levels"][2], color="tab:green", alpha=0.15, label="threshold..")
        ax.set(title=f"{m}: recruitment", xlabel="intensity", ylabel="torque / max", xlim=(0, hi))
        ax = axes[r][2]
        ax.plot(c["trace_t"], c["trace"], lw=0.6)
        ax.plot(c["probe_times"], c["probe_peaks"], "o")
        ax.axvspan(0, c["fatigue_end_s"], color="tab:orange", alpha=0.1)
        ax.set(
            title=f"{m}: fatigue and recovery",
            xlabel="s",
            ylabel=f"torque about {c['joint']} (N m)",
        )
    for i, j in enumerate(joints[:3]):
        c = v.curves[j]
        ax = axes[rows - 1][i]
        q, moment = np.asarray(c["angles"]), np.asarray(c["moments"])
        ax.plot(q, moment, label="elastic moment")
        band = PASSIVE_BANDS.get((v.rig, j))
        if band is not None:
            m0 = float(np.interp(c["angle"], q, moment))
            near = np.abs(q - c["angle"]) <= STIFFNESS_SPAN
            dq = q[near] - c["angle"]
            ax.fill_between(
                q[near],
                m0 - band.low * dq,
                m0 - band.high * dq,
                alpha=0.2,
                label="stiffness band at the check angle",
            )
        ax.axvline(c["angle"], color="k", lw=0.5)
        ax.set(title=f"{j}: passive moment", xlabel="q (rad)", ylabel="N m")
        ax.legend(fontsize=7)
    for i in range(len(joints[:3]) if joints else 3, 3):
        if joints:
            axes[rows - 1][i].axis("off")
    return finish(plt, fig, path, f"fesmj validate {v.participant} ({v.rig})")


def write(v: Validation, out: Path) -> list[Path]:
    """``validation.md``, ``validation.json`` and ``validation.png`` in ``out`` (atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "validation.md", markdown(v))
    write_atomic(out / "validation.json", summary_json(v))
    return [out / "validation.md", out / "validation.json", figure(v, out / "validation.png")]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("participant", help="participant name (fesmj list) or a TOML file with --rig")
    p.add_argument("--rig", help="the participant's rig (default: the rig that has it)")
    p.add_argument("--out", default="out/validate", help="output folder (default: out/validate)")
    p.add_argument(
        "--emd-increase-ms",
        type=float,
        default=0.0,
        help="required EMD increase with fatigue, ms (default 0: fatigued >= fresh)",
    )


def cmd_validate(args: argparse.Namespace) -> int:
    """Run :func:`fesmj.experiment.validate.validate`, print the table, write the files; 0 if all
    checks pass, else 1."""
    v = validate(args.participant, args.rig, Protocol(emd_increase_ms=args.emd_increase_ms))
    buffer = io.StringIO()
    buffer.write("\n".join(table_lines(v)) + "\n")
    print(buffer.getvalue(), end="")
    for path in write(v, Path(args.out)):
        print(f"wrote {path}")
    return 0 if v.passed else 1
