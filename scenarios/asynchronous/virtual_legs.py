"""The virtual legs of paper 004 (Downey 2015): four seeded cohorts of pulse-level quadriceps.

    python -m fesmj.scenarios.asynchronous.virtual_legs [--check]

writes (or, with ``--check``, compares) ``models/leg_extension/participants/downey-*.toml``:

* ``downey-sci-*`` (8 legs, Ch. 2 SCI: subjects A-D, left and right) and ``downey-ab-*`` (8 legs,
  Ch. 2 able-bodied), ``downey-ripple-a`` ... ``-l`` (12 legs, Ch. 3), ``downey-tracking-*``
  (8 legs, Chs. 4 and 5).

Every leg is a quadriceps of six motor-unit pools (distal pools ``d1`` .. ``d4`` under the four
asynchronous channels' distal electrodes, overlap pools ``o13``, ``o24`` under the proximal
electrodes that channels 1 and 3, 2 and 4 share; paper 004 Fig. 2-2) with Ding's twitch model and
pulse-driven fatigue (:mod:`fesmj.parts.muscle`). Per leg, drawn from lognormal distributions
(median, log-SD) whose values and sources are in :data:`COHORTS` and the model README
(section "Paper 004 cohorts"): twitch time constants, fatigue constants, strength, the conventional
electrode's recruitment, each electrode's coupling (how many times lower its thresholds are than the
conventional electrode's, with the per-channel spread of paper 004 Table 5-1) and, where a protocol
needs them, the MVC and the comfort limit (``[estimates.lab]``). The tracking legs are instead
fitted to their own row of Table 5-1 (:func:`fit_table_5_1`). Forces, twitch and recruitment are
fixed by these numbers; the force-length, force-velocity and passive knee values are
``subject1-rl``'s (the papers give none).

A file's ``[paper.*]`` tables (the paper's rows for that leg) and ``[gains.*]`` tables (tuned by
:mod:`fesmj.scenarios.asynchronous.tuning`) are kept when it is rewritten; everything else is
generated.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fesmj.models import participants_dir
from fesmj.parts.muscle.twitch import DING_2003, DING_2007_SCI, train_response
from fesmj.scenarios.asynchronous.multichannel import CHANNELS, recruitment_range, rheobase

RIG = "leg_extension"
SIDES = ("l", "r")
OVERLAP_SHARE = 0.05  #: share of the muscle in each overlap pool (module docstring; README)
#: saturation / threshold of a recruitment curve (paper 001 Table 1, Subject 1 RL)
SATURATION_RATIO = 80.0 / 30.0
#: median distal coupling of the drawn cohorts: the geometric mean of the tracking legs' fitted
#: couplings (2.0724 when this value was set; kept fixed so that refitting the tracking legs does
#: not redraw the others)
BASE_COUPLING = 2.07
#: current density under a proximal (2 x 3.5 in) vs a distal (1.5 x 3.5 in) electrode
PROXIMAL_DENSITY = 5.25 / 7.0
#: m: moment arm x f_L of the quadriceps at the locked knee (q = 0)
TORQUE_PER_NEWTON = 0.0403160 * 0.833166
#: paper 004 section 5.4.5
RECRUITMENT_TEST = {"current_mA": 70.0, "frequency": 64.0, "stop_Nm": 25.0}
#: subject1-rl's force-length, force-velocity and passive knee as they were when these cohorts were
#: drawn and their tracking gains tuned (the papers give none of these). The paper-001/002 legs have
#: since moved to the relaxed knee viscosity B3 = 0.41 N m s/rad (Gallasch et al. 2005); these keep
#: the FES-state 1.5 (same study) so that the tuned async-rise / switched gains stay valid: B3 only
#: matters in their tracking scenarios, not in the isometric ones.
SHARED = {
    "force_length": {
        "optimal_fiber_length": 0.09,
        "width": 0.6,
        "optimal_pose": {"knee_joint": 0.5236},
    },
    "force_velocity": {"max_velocity": 0.5},
    "passive": {"k1": 13.6, "k2": 0.6, "k3": 0.175, "B1": 0.2, "B2": 10.0, "B3": 1.5},
}


@dataclass(frozen=True)
class Cohort:
    """A cohort's distributions: each ``(median, log-SD)`` (lognormal; log-SD 0: fixed)."""

    prefix: str
    labels: tuple[str, ...]
    seed: int
    description: str
    twitch: dict[str, tuple[float, float]]
    fatigue: dict[str, tuple[float, float]]
    threshold_mA: tuple[float, float]  #: conventional electrode, mA at 350 us
    full_torque_Nm: tuple[float, float] | None = None  #: drawn directly (SCI) ...
    mvc_Nm: tuple[float, float] | None = None  #: ... or as a fraction of the MVC
    full_of_mvc: float = 0.6
    comfort_mA: tuple[float, float] | None = None
    sources: dict[str, str] = field(default_factory=dict)

    def legs(self) -> list[tuple[str, str]]:
        def stem(lab: str) -> str:
            return lab.lower().replace(" - ", "-").replace("left", "l").replace("right", "r")

        return [(f"{self.prefix}-{stem(lab)}", lab) for lab in self.labels]


def _subject_legs(subjects: str = "ABCD") -> tuple[str, ...]:
    return tuple(f"{s} - {side}" for s in subjects for side in ("Left", "Right"))


AB_TWITCH = {
    "tauc": (0.011, 0.15),
    "tau1": (DING_2003["tau1"], 0.1),
    "tau2": (DING_2003["tau2"], 0.1),
    "km": (DING_2003["km"], 0.0),
}
SCI_TWITCH = {
    k: (v, 0.15 if k == "tauc" else (0.1 if k != "km" else 0.0))
    for k, v in DING_2007_SCI.items()
    if k != "r0_offset"
}
AB_FATIGUE = {"pulses": (2000.0, 0.45), "recovery_time": (97.0, 0.3), "min_fitness": (0.1, 0.0)}
SCI_FATIGUE = {"pulses": (840.0, 0.35), "recovery_time": (238.0, 0.3), "min_fitness": (0.23, 0.0)}
SOURCES = {
    "twitch": (
        "AB: Ding et al. 2003 (cocofest DingModelFrequency) with tau_c 11 ms (Ding et al. 2007's "
        "fitted value), calibrated to paper 004 Table 3-1 (C20 ripple) and Table 3-2 (A8 / A16 "
        "torque); SCI: Ding et al. 2007 (cocofest DingModelPulseWidthFrequency); log-SD 0.15 "
        "(tau_c), 0.1"
    ),
    "fatigue": (
        "fitted to the cohort means of paper 004 Tables 2-2..2-5 (fatigue time and index of A8, "
        "A16, C32, C64) with the pulse-fatigue model; log-SD from the tables' relative SDs"
    ),
    "recruitment": (
        "conventional threshold: paper 001 Table 1 range (30-80 mA); couplings: paper 004 Table "
        "5-1's channel / conventional ratios (per-channel median and log-SD 0.41)"
    ),
}
COHORTS = {
    "sci": Cohort(
        "downey-sci",
        _subject_legs(),
        4002,
        "spinal cord injured leg, paper 004 Ch. 2 (isometric fatigue)",
        SCI_TWITCH,
        SCI_FATIGUE,
        threshold_mA=(60.0, 0.2),
        full_torque_Nm=(50.0, 0.35),
        sources=SOURCES,
    ),
    "ab": Cohort(
        "downey-ab",
        _subject_legs(),
        4003,
        "able-bodied leg, paper 004 Ch. 2 (isometric fatigue)",
        AB_TWITCH,
        AB_FATIGUE,
        threshold_mA=(30.0, 0.2),
        mvc_Nm=(200.0, 0.2),
        sources=SOURCES,
    ),
    "ripple": Cohort(
        "downey-ripple",
        tuple("ABCDEFGHIJKL"),
        4004,
        "able-bodied leg, paper 004 Ch. 3 (force ripple)",
        AB_TWITCH,
        AB_FATIGUE,
        threshold_mA=(28.0, 0.1),
        mvc_Nm=(200.0, 0.3),
        comfort_mA=(50.0, 0.2),
        sources=SOURCES,
    ),
    "tracking": Cohort(
        "downey-tracking",
        _subject_legs(),
        4005,
        "able-bodied leg, paper 004 Chs. 4-5 (tracking)",
        AB_TWITCH,
        AB_FATIGUE,
        threshold_mA=(30.0, 0.0),
        mvc_Nm=(200.0, 0.2),
        sources=SOURCES,
    ),
}


def _draw(rng: np.random.Generator, median: float, sd: float) -> float:
    return float(median * math.exp(sd * rng.standard_normal())) if sd > 0 else float(median)


def _sig(x: float, digits: int = 5) -> float:
    return float(f"{x:.{digits}g}")


def pools(
    distal: list[tuple[float, float]], overlap: list[tuple[float, float]]
) -> list[dict[str, Any]]:
    """The six pool tables: distal (threshold, saturation) in mA at 350 us for d1..d4, overlap for
    o13, o24."""
    share = (1.0 - 2.0 * OVERLAP_SHARE) / 4.0
    out = [
        {
            "name": f"d{i + 1}",
            "share": share,
            "channels": [CHANNELS[i]],
            "threshold": _sig(lo),
            "saturation": _sig(hi),
        }
        for i, (lo, hi) in enumerate(distal)
    ]
    for name, (a, b), (lo, hi) in zip(("o13", "o24"), ((0, 2), (1, 3)), overlap, strict=True):
        out.append(
            {
                "name": name,
                "share": OVERLAP_SHARE,
                "channels": [CHANNELS[a], CHANNELS[b]],
                "threshold": _sig(lo),
                "saturation": _sig(hi),
            }
        )
    return out


def electrode_ranges(threshold: float, couplings: list[float]) -> tuple[list, list]:
    """Distal and overlap (threshold, saturation) in mA at 350 us from the conventional threshold
    and the four distal couplings; an overlap pool's coupling is the geometric mean of its two
    channels' times the proximal electrode's relative current density."""
    rng = [(threshold / k, threshold * SATURATION_RATIO / k) for k in couplings]
    over = [math.sqrt(couplings[a] * couplings[b]) * PROXIMAL_DENSITY for a, b in ((0, 2), (1, 3))]
    return rng, [(threshold / k, threshold * SATURATION_RATIO / k) for k in over]


def effectiveness(pulse_width: np.ndarray, torque: np.ndarray) -> float:
    """Paper 004 section 5.4.5's control effectiveness (N m/us) of a pulse-width ramp: the slope of
    the line fitted to the part of the recruitment curve between 10 % and 90 % of the ramp's final
    torque (the ramp stops at 25 N m or 500 us; the paper says "the linear slope of the recruitment
    curve")."""
    top = float(torque[-1])
    m = (torque >= 0.1 * top) & (torque <= 0.9 * top)
    if m.sum() < 2:
        return math.nan
    return float(np.polyfit(pulse_width[m], torque[m], 1)[0])


def static_ramp(
    table: dict[str, Any], channel: str | None, x64: float
) -> tuple[np.ndarray, np.ndarray]:
    """The recruitment test of :data:`RECRUITMENT_TEST` on a leg's muscle table without dynamics or
    fatigue: torque (N m) at each pulse width (us, 1 us steps from 20) of ``channel`` alone (None:
    conventional), up to 25 N m or 500 us."""
    pw = np.arange(20.0, 501.0)
    torque = np.zeros_like(pw)
    for pool in table["pools"]:
        if channel is not None and channel not in pool["channels"]:
            continue
        source = pool if channel is not None else table
        lo, hi = recruitment_range(
            (source["threshold"], source["saturation"]),
            "pulse_width",
            RECRUITMENT_TEST["current_mA"],
        )
        torque += table["max_force"] * pool["share"] * np.clip((pw - lo) / (hi - lo), 0.0, 1.0)
    torque *= TORQUE_PER_NEWTON * x64
    stop = (
        int(np.argmax(torque >= RECRUITMENT_TEST["stop_Nm"]))
        if torque[-1] >= RECRUITMENT_TEST["stop_Nm"]
        else len(pw) - 1
    )
    return pw[: stop + 1], torque[: stop + 1]


def _bisect(f, lo: float, hi: float, n: int = 60) -> float:
    """x in [lo, hi] (log scale) with f(x) = 0 for increasing f (the nearer end if none)."""
    if f(lo) >= 0:
        return lo
    if f(hi) <= 0:
        return hi
    for _ in range(n):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return math.sqrt(lo * hi)


def fit_table_5_1(muscle: dict[str, Any], row: dict[str, float], x64: float) -> dict[str, Any]:
    """A tracking leg fitted to its row of Table 5-1 (``conventional``, ``ch1`` .. ``ch4``, N m/us),
    its strength given: the conventional threshold from the conventional effectiveness (a higher
    threshold spreads recruitment over more microseconds at 70 mA), then each distal coupling from
    its channel's (the overlap couplings follow; iterated to a fixed point). A coupling stays below
    the value that puts its channel's threshold under the device's 20 us (where a ramp from 20 us
    would start recruited)."""
    m = dict(muscle)
    couplings = [1.0] * 4

    def conv(threshold):
        m["threshold"], m["saturation"] = threshold, threshold * SATURATION_RATIO
        m["pools"] = pools(*electrode_ranges(threshold, couplings))
        return row["conventional"] - effectiveness(*static_ramp(m, None, x64))

    threshold = _sig(_bisect(conv, 5.0, 140.0))
    m["threshold"], m["saturation"] = threshold, _sig(threshold * SATURATION_RATIO)
    i_test = RECRUITMENT_TEST["current_mA"]
    # the coupling with a 21 us threshold at 70 mA
    top = rheobase(threshold) / rheobase(i_test, 21.0)
    for _ in range(12):
        for i, c in enumerate(CHANNELS):

            def slope(k, i=i, c=c):
                ks = couplings[:i] + [k] + couplings[i + 1 :]
                m["pools"] = pools(*electrode_ranges(threshold, ks))
                return effectiveness(*static_ramp(m, c, x64)) - row[c]

            couplings[i] = _bisect(slope, 0.05, top)
    m["pools"] = pools(*electrode_ranges(threshold, couplings))
    return m


def channel_spread(rows: list[dict[str, float]]) -> tuple[list[float], float]:
    """Table 5-1's per-channel mean log-ratio to the conventional electrode and the pooled SD of
    the log-ratios about those means, from the tracking legs' rows."""
    r = np.log(np.array([[row[c] / row["conventional"] for c in CHANNELS] for row in rows]))
    return r.mean(axis=0).tolist(), float((r - r.mean(axis=0)).std(ddof=1))


def draw_leg(
    cohort: Cohort,
    rng: np.random.Generator,
    spread: tuple[list[float], float, float],
    row: dict[str, float] | None,
) -> tuple[dict[str, Any], dict[str, float]]:
    """One leg's muscle table and lab measurements (MVC, comfort limit). Draw order, per leg: twitch
    (sorted keys), fatigue (sorted keys), conventional threshold, coupling offsets of ch1..ch4,
    strength, comfort limit (each only where the cohort has it)."""
    twitch = {k: _sig(_draw(rng, *cohort.twitch[k])) for k in sorted(cohort.twitch)}
    fatigue = {
        "model": "pulse",
        **{k: _sig(_draw(rng, *cohort.fatigue[k])) for k in sorted(cohort.fatigue)},
    }
    threshold = _sig(_draw(rng, *cohort.threshold_mA))
    offsets = [mean + spread[1] * rng.standard_normal() for mean in spread[0]]
    m: dict[str, Any] = {
        "threshold": threshold,
        "saturation": _sig(threshold * SATURATION_RATIO),
        "emd": 0.0,
        "max_force": 0.0,
        "twitch": twitch,
        "fatigue": fatigue,
        "force_length": dict(SHARED["force_length"]),
        "force_velocity": dict(SHARED["force_velocity"]),
    }
    lab: dict[str, float] = {}
    if cohort.mvc_Nm is not None:
        lab["mvc_Nm"] = _sig(_draw(rng, *cohort.mvc_Nm), 4)
        full = cohort.full_of_mvc * lab["mvc_Nm"]
    else:
        full = _draw(rng, *cohort.full_torque_Nm)
    m["max_force"] = _sig(full / TORQUE_PER_NEWTON, 5)
    if row is not None:
        return fit_table_5_1(m, row, train_response(twitch, 64.0, 2.0)[0]), lab
    base = math.exp(float(np.mean(spread[0])))
    couplings = [spread[2] * math.exp(o) / base for o in offsets]
    if cohort.comfort_mA is not None:
        lab["comfort_limit_mA"] = float(min(126, 2 * round(_draw(rng, *cohort.comfort_mA) / 2)))
    m["pools"] = pools(*electrode_ranges(threshold, couplings))
    return m, lab


def generate(
    name: str, existing: dict[str, dict[str, Any]], spread: tuple[list[float], float, float]
) -> dict[str, dict]:
    """The participant data of cohort ``name``, leg file stem -> TOML data (``existing``: the
    current files' data, whose ``paper`` and ``gains`` tables are kept and whose Table 5-1 rows fit
    the tracking legs)."""
    cohort = COHORTS[name]
    rng = np.random.default_rng(cohort.seed)
    out = {}
    for stem, label in cohort.legs():
        old = existing.get(stem, {})
        row = old.get("paper", {}).get("table_5_1") if name == "tracking" else None
        muscle, lab = draw_leg(cohort, rng, spread, row)
        data: dict[str, Any] = {
            "description": f"Virtual {cohort.description}: subject-leg {label}",
            "source": (
                "Generated by python -m fesmj.scenarios.asynchronous.virtual_legs "
                f"(cohort '{name}', seed {cohort.seed}) from the distributions of "
                "fesmj.scenarios.asynchronous.virtual_legs.COHORTS, documented with their sources "
                "in models/leg_extension/README.md (Paper 004 cohorts). "
                f"Twitch: {cohort.sources['twitch']}. "
                f"Fatigue: {cohort.sources['fatigue']}. "
                f"Recruitment: {cohort.sources['recruitment']}."
            ),
            "muscles": {"quadriceps": muscle},
            "joints": {"knee_joint": {"passive": dict(SHARED["passive"])}},
        }
        if old.get("paper"):
            data["paper"] = old["paper"]
        if lab:
            data["estimates"] = {
                "lab": {
                    "source": (
                        "drawn (fesmj.scenarios.asynchronous.virtual_legs): what the lab measures"
                    ),
                    **lab,
                }
            }
        if old.get("gains"):
            data["gains"] = old["gains"]
        out[stem] = data
    return out


def read_existing() -> dict[str, dict[str, Any]]:
    folder = participants_dir(RIG)
    return {p.stem: tomllib.loads(p.read_text()) for p in sorted(folder.glob("downey-*.toml"))}


def generate_all(existing: dict[str, dict[str, Any]]) -> dict[str, dict]:
    """Every cohort: the tracking legs fitted to Table 5-1; the others' distal couplings have the
    median :data:`BASE_COUPLING` and Table 5-1's per-channel log-ratios and spread about it."""
    rows = [
        existing[s]["paper"]["table_5_1"] for s, _ in COHORTS["tracking"].legs() if s in existing
    ]
    means, sd = channel_spread(rows)
    out = generate("tracking", existing, (means, sd, 1.0))
    for name in ("sci", "ab", "ripple"):
        out.update(generate(name, existing, (means, sd, BASE_COUPLING)))
    return out


# ---------------------------------------------------------------- TOML


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"""' + v + '"""' if len(v) > 90 else '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


INLINE = {"twitch", "optimal_pose"}


def _is_table(k: str, v: Any) -> bool:
    return isinstance(v, dict) and k not in INLINE


def _is_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def to_toml(data: dict[str, Any], path: tuple[str, ...] = (), header: bool = True) -> str:
    """TOML text of ``data``: scalars and lists (the small tables of :data:`INLINE` inline) under
    the table's header, then its tables as sections, then its lists of tables as arrays of
    tables."""
    blocks = []
    scalars = [
        f"{k} = {_value(v)}" for k, v in data.items() if not _is_table(k, v) and not _is_array(v)
    ]
    if scalars:
        blocks.append("\n".join(([f"[{'.'.join(path)}]"] if path and header else []) + scalars))
    blocks += [to_toml(v, (*path, k)) for k, v in data.items() if _is_table(k, v)]
    for k, v in data.items():
        if _is_array(v):
            blocks += [
                f"[[{'.'.join((*path, k))}]]\n" + to_toml(row, (*path, k), header=False).strip()
                for row in v
            ]
    text = "\n\n".join(b.strip() for b in blocks if b.strip())
    return text + "\n" if not path else text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m fesmj.scenarios.asynchronous.virtual_legs",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--check", action="store_true", help="report files that differ; write nothing")
    args = ap.parse_args(argv)
    existing = read_existing()
    folder = participants_dir(RIG)
    changed = 0
    for stem, data in generate_all(existing).items():
        path = folder / f"{stem}.toml"
        text = to_toml(data)
        if path.exists() and path.read_text() == text:
            continue
        changed += 1
        print(f"{'differs' if args.check else 'wrote'}: {path}")
        if not args.check:
            path.write_text(text)
    print(f"{changed} file(s) {'differ' if args.check else 'written'}")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
