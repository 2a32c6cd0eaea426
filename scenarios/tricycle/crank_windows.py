"""Crank-angle stimulation windows (paper 003 eq 4): each muscle is stimulated only where it drives
its crank forward, computed from the rig's closed-chain kinematics.

For a muscle m on the leg of crank q, its torque transfer ratio is the crank torque per newton of
muscle tension (virtual work on the closed chain, :mod:`fesmj.rig.closed_chain`):

    T_m(q) = -dL_m/dq = -sum_j (dL_m/d theta_j) (d theta_j/dq)      (m)

i.e. the muscle's moment arm at each joint it spans times that joint's transfer ratio. Its window
(eq 4) is where the ratio is at least ``threshold`` times its maximum over the cycle,

    sigma_m(q) = 1 if T_m(q) >= threshold max_q T_m(q), else 0,

evaluated at the advanced angle q_stim = q + ``advance`` q' (Sec. V-B: ``advance`` = 0.1 s
compensates the electromechanical delay; 30 deg at 50 RPM). Each leg's windows come from its own
chain and its own crank angle; on a symmetric rig with the cranks pi apart (q_R = q_L + pi) the
right leg's windows are the left's shifted by pi in the left crank's angle (and equal in its own).

The pattern's inputs are one stimulation signal per crank (paper 003 eq 2: one u_h per side, sent to
all of that side's muscles): ``signals`` maps each crank joint to its signal (default
``u_h_<side>``, ``crank_left`` -> ``u_h_left``). Each channel (named after its muscle actuator) gets
``sigma_m(q_stim) u_h``. Recorded signals: ``sigma_<channel>`` (0 or 1), ``q_stim_<side>`` (rad,
wrapped to [0, 2 pi)) and ``u_h_<side>`` (the input it gated, stimulator units: what the
scenario's metrics read, whichever controller sent it). ``windows`` overrides the computed window
of a channel with explicit intervals in degrees, ``[[start, end], ...]`` (an interval may wrap
through 360).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from fesmj.errors import ParameterError, UnknownNameError, in_range, non_negative
from fesmj.parts.pattern import Pattern
from fesmj.rig.closed_chain import ClosedChain, find_legs

#: Grid of the window tables: crank-angle cells per revolution (0.5 deg).
CELLS = 720
TWO_PI = 2.0 * math.pi


def crank_windows(
    p: list[float],
    tables: Sequence[Sequence[float]],
    legs: Sequence[tuple[int, int, int, Sequence[int]]],
    readings: Sequence[float],
    values: Sequence[float],
    commands: list[float],
    signals: list[float],
) -> None:
    """Kernel of :class:`CrankWindows`: ``p = [advance, cells / 2 pi]``; ``tables[c]`` the
    0/1 window of channel c on the grid; ``legs``: per crank
    ``(i_angle, i_velocity, input index, channels)``. Writes each channel's command and the signals
    (sigma per channel, then q_stim per leg, then the input u_h per leg)."""
    advance, scale = p[0], p[1]
    n_channels = len(commands)
    for k, (iq, iv, iu, channels) in enumerate(legs):
        q_stim = (readings[iq] + advance * readings[iv]) % TWO_PI
        cell = int(q_stim * scale) % len(tables[0])  # (-1e-17) % 2 pi is 2 pi: cell 0 again
        u = values[iu]
        for c in channels:
            sigma = tables[c][cell]
            signals[c] = sigma
            commands[c] = sigma * u
        signals[n_channels + k] = q_stim
        signals[n_channels + len(legs) + k] = u


def crank_windows_flat(p, t, readings, values, commands, signals) -> None:
    """:func:`crank_windows` with everything in one flat ``p`` (the pattern kernel form,
    :meth:`CrankWindows.kernel_params`): ``[advance, cells / 2 pi, cells, n_legs, per leg (i_angle,
    i_velocity, input index, n, its n channels), then each channel's table (cells values)]``."""
    advance, scale, cells, n_legs = p[0], p[1], int(p[2]), int(p[3])
    n_channels = len(commands)
    base = tables_at(p)
    i = 4
    for k in range(n_legs):
        iq, iv, iu, n = int(p[i]), int(p[i + 1]), int(p[i + 2]), int(p[i + 3])
        q_stim = (readings[iq] + advance * readings[iv]) % TWO_PI
        cell = int(q_stim * scale) % cells  # (-1e-17) % 2 pi is 2 pi: cell 0 again
        u = values[iu]
        i += 4
        for j in range(n):
            c = int(p[i + j])
            sigma = p[base + c * cells + cell]
            signals[c] = sigma
            commands[c] = sigma * u
        i += n
        signals[n_channels + k] = q_stim
        signals[n_channels + n_legs + k] = u


def tables_at(p) -> int:
    """Where the window tables start in :func:`crank_windows_flat`'s ``p``."""
    i = 4
    for _ in range(int(p[3])):
        i += 4 + int(p[i + 3])
    return i


def transfer_ratios(model, cells: int = CELLS) -> dict[str, dict[str, np.ndarray]]:
    """Per crank joint: ``angles`` (rad, the grid), ``T_<joint>`` (each leg joint's d theta/dq) and
    ``T_<tendon>`` (-dL/dq, m, for every tendon the leg moves), from :class:`ClosedChain`."""
    angles = np.arange(cells) * (TWO_PI / cells)
    out = {}
    for leg in find_legs(model):
        sweep = ClosedChain(model, leg).sweep(angles)
        ratios = {"angles": angles}
        for j, joint in enumerate(leg.joints):
            ratios[f"T_{joint}"] = sweep["T"][:, j]
        for t in range(model.ntendon):
            if np.any(np.abs(sweep["dL_dq"][:, t]) > 1e-9):
                ratios[f"T_{model.tendon(t).name}"] = -sweep["dL_dq"][:, t]
        out[leg.crank] = ratios
    return out


def window_table(ratio: np.ndarray, threshold: float) -> np.ndarray:
    """0/1 cells where ``ratio`` >= ``threshold`` max(ratio) (all 0 if the muscle never drives the
    crank)."""
    peak = float(np.max(ratio))
    if peak <= 0.0:
        return np.zeros(len(ratio))
    return (ratio >= threshold * peak).astype(float)


def intervals(table: np.ndarray) -> list[tuple[float, float]]:
    """The window's intervals ``(start, end)`` in degrees (end may be below start: wraps through
    360)."""
    n = len(table)
    on = table > 0.5
    if on.all():
        return [(0.0, 360.0)]
    starts = [i for i in range(n) if on[i] and not on[i - 1]]
    out = []
    for s in starts:
        e = s
        while on[(e + 1) % n]:
            e += 1
        out.append((s * 360.0 / n, ((e + 1) % n) * 360.0 / n))
    return out


def table_from_intervals(spans: Sequence[Sequence[float]], cells: int = CELLS) -> np.ndarray:
    angles = np.arange(cells) * (360.0 / cells)
    table = np.zeros(cells)
    for start, end in spans:
        start, end = float(start) % 360.0, float(end) % 360.0
        table[
            (angles >= start) & (angles < end)
            if start <= end
            else (angles >= start) | (angles < end)
        ] = 1.0
    return table


class CrankWindows(Pattern):
    """Stimulation windows from the rig's torque transfer ratios (module docstring).

    ``threshold``: fraction of each muscle's peak transfer ratio that opens its window (default 0.5,
    half the peak); ``advance`` (s): q_stim = q + advance q' (default 0.1, paper 003 Sec. V-B);
    ``signals``: crank joint -> input signal; ``angle_sensors`` / ``velocity_sensors``: crank
    joint -> sensor (default ``<crank>_angle`` / ``<crank>_velocity``); ``windows``:
    channel -> intervals in degrees, replacing the computed window.
    """

    def __init__(
        self,
        threshold: float = 0.5,
        advance: float = 0.1,
        signals: Mapping[str, str] | None = None,
        angle_sensors: Mapping[str, str] | None = None,
        velocity_sensors: Mapping[str, str] | None = None,
        windows: Mapping[str, Sequence[Sequence[float]]] | None = None,
    ):
        self.threshold = in_range("threshold", threshold, 0.0, 1.0)
        self.advance = non_negative("advance", advance)
        self.signals_of = dict(signals or {})
        self.angle_sensors, self.velocity_sensors = (
            dict(angle_sensors or {}),
            dict(velocity_sensors or {}),
        )
        self.explicit = {
            c: [list(map(float, w)) for w in spans] for c, spans in (windows or {}).items()
        }
        self.p = [self.advance, CELLS / TWO_PI]
        self._flat: list[float] | None = None  # kernel_params, built once per bind and advance

    def bind(self, rig, channels: Sequence[str]) -> None:
        model = rig.model
        ratios = transfer_ratios(model)
        owner: dict[str, tuple[str, np.ndarray]] = {}
        for crank, table in ratios.items():
            for c in channels:
                tendon = _tendon_of(model, c)
                if f"T_{tendon}" in table:
                    owner[c] = (crank, table[f"T_{tendon}"])
        missing = [c for c in channels if c not in owner]
        if missing:
            raise UnknownNameError(
                "stimulator channel on a crank-driven leg (a muscle actuator whose tendon the "
                "leg moves)",
                missing[0],
                [c for c in channels if c in owner],
            )
        unknown = [c for c in self.explicit if c not in channels]
        if unknown:
            raise UnknownNameError("stimulator channel (windows)", unknown[0], channels)
        self.ratios, self.channel_crank = ratios, {c: owner[c][0] for c in channels}
        self._flat = None
        self.tables = [
            list(
                table_from_intervals(self.explicit[c])
                if c in self.explicit
                else window_table(owner[c][1], self.threshold)
            )
            for c in channels
        ]
        cranks = list(dict.fromkeys(self.channel_crank[c] for c in channels))
        self.inputs = tuple(self.signals_of.get(k, f"u_h_{_side(k)}") for k in cranks)
        self.legs = [
            (
                rig.sensor_index(self.angle_sensors.get(k, f"{k}_angle")),
                rig.sensor_index(self.velocity_sensors.get(k, f"{k}_velocity")),
                i,
                [c for c, name in enumerate(channels) if self.channel_crank[name] == k],
            )
            for i, k in enumerate(cranks)
        ]
        # the input each leg's windows gate (u_h_<side>): what the stimulation controller sent,
        # recorded as pattern/u_h_<side> whichever controller it was
        self.signal_names = (
            tuple(f"sigma_{c}" for c in channels)
            + tuple(f"q_stim_{_side(k)}" for k in cranks)
            + tuple(f"u_h_{_side(k)}" for k in cranks)
        )
        self.signal_units = {
            **{f"sigma_{c}": "1" for c in channels},
            **{f"q_stim_{_side(k)}": "rad" for k in cranks},
        }
        super().bind(rig, channels)

    def intervals(self) -> dict[str, list[tuple[float, float]]]:
        """Each channel's window as intervals in degrees of its own crank's angle."""
        return {c: intervals(np.array(t)) for c, t in zip(self.channels, self.tables, strict=True)}

    kernel = staticmethod(crank_windows_flat)

    def kernel_params(self) -> list[float]:
        """The kernel's flat parameters: advance, cells per rad, cells, legs, each leg's sensor
        and input indices and channels, then every channel's window table (about 1450 values on
        the tricycle). The tables are fixed at :meth:`bind`, so the list is built again only when
        ``advance`` changes (a compiled call gathers it every time)."""
        if self._flat is None or self._flat[0] != self.advance:
            p = [self.advance, CELLS / TWO_PI, float(CELLS), float(len(self.legs))]
            for iq, iv, iu, channels in self.legs:
                p += [float(iq), float(iv), float(iu), float(len(channels)), *map(float, channels)]
            self._flat = p + [float(v) for table in self.tables for v in table]
        return self._flat

    def apply(self, t, readings, values, commands) -> None:
        crank_windows(self.p, self.tables, self.legs, readings, values, commands, self.signals)


def _side(crank: str) -> str:
    return crank[len("crank_") :] if crank.startswith("crank_") else crank


def _tendon_of(model, actuator: str) -> str:
    try:
        a = model.actuator(actuator)
    except KeyError:
        raise UnknownNameError(
            "muscle actuator (stimulator channel)",
            actuator,
            [model.actuator(i).name for i in range(model.nu)],
        ) from None
    if int(model.actuator_trntype[a.id]) != int(mujoco.mjtTrn.mjTRN_TENDON):
        raise ParameterError(
            f"actuator '{actuator}'", "not on a tendon", "a muscle actuator on a tendon"
        )
    return model.tendon(int(model.actuator_trnid[a.id, 0])).name
