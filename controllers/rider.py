"""The rider's own joint torques on the tricycle (not stimulated): a Parkinsonian tremor and the
volitional effort of paper 003's Protocol C (Sec. V-B: P4 "was only shown a plot of the desired
cadence and the measured cadence for their right side").

Outputs: the rig's rider actuators ``rider_hip_<side>`` and ``rider_knee_<side>`` (net joint
torques, N m, positive towards extension), both sides. Per side x and joint j:

    tau_j,x = A_j,x sin(2 pi f t + phi_x)                       tremor (rest tremor, 4-6 Hz)
            + E(t) T_j,x(q_x) / <T_hip^2 + T_knee^2>            volition

**Tremor.** Amplitudes ``tremor`` (N m, ``{"hip_left": ..., "knee_right": ...}``) at ``frequency``
(Hz), the right side in anti-phase (``phi`` = 0 left, pi right).

**Volition.** The rider pushes towards the displayed cadence: a human-operator model on the
cadence error of the displayed side, e_w = q_d' - q_x' (rad/s), from ``t_on``:

    tau_h E_c' = -E_c + k_p e_w + k_i integral(e_w),      E = clip(E_c, 0, E_max)

(first-order lag ``tau_h``, s, for perception and reaction; the integral stops while E is at a
bound, anti-windup). E (N m) is the crank torque the rider aims at; he makes it with hip and knee
torques proportional to their transfer ratios T_j(q) = d theta_j / dq
(:mod:`fesmj.rig.closed_chain`), so the crank gets E (T_hip^2 + T_knee^2) / <T_hip^2 + T_knee^2>: E
on average over a revolution, more where the leg can push. Joint torques are clipped to the
actuators' ranges by MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from fesmj.errors import ParameterError, non_negative, positive
from fesmj.parts.controller import KernelController
from fesmj.parts.trajectories import Trajectory
from fesmj.rig.closed_chain import ClosedChain, find_legs

SIDES = ("left", "right")
CELLS = 720
JOINTS = ("hip", "knee")


def rider(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`Rider`: ``p = [2 pi f, A_hip,L, A_knee,L, A_hip,R, A_knee,R, k_p, k_i,
    tau_h, E_max, t_on, dt, i_displayed_velocity, i_angle_L, i_angle_R, cells / 2 pi, then the
    gain tables g_hip,L, g_knee,L, g_hip,R, g_knee,R (cells each)]``, ``s = [E_c, integral]``;
    signals (effort, cadence_error_rpm)."""
    w_t = p[0] * t
    tremor = math.sin(w_t)
    effort = 0.0
    e_w = 0.0
    if t >= p[9] and (p[5] or p[6]):
        e_w = ref[1] - y[int(p[11])]
        e_c, integral = s[0], s[1]
        effort = 0.0 if e_c < 0.0 else (p[8] if e_c > p[8] else e_c)
        a = p[10] / (p[7] + p[10])
        s[0] = e_c + a * (p[5] * e_w + p[6] * integral - e_c)
        if effort == e_c:
            s[1] = integral + e_w * p[10]
    n = int(p[14] * 2.0 * math.pi + 0.5)
    for x in range(2):
        cell = int((y[int(p[12 + x])] % (2.0 * math.pi)) * p[14])
        base = 15 + 2 * n * x
        sign = tremor if x == 0 else -tremor
        out[2 * x] = p[1 + 2 * x] * sign + effort * p[base + cell]
        out[2 * x + 1] = p[2 + 2 * x] * sign + effort * p[base + n + cell]
    sig[0], sig[1] = effort, e_w * 60.0 / (2.0 * math.pi)


class Rider(KernelController):
    """The rider's own joint torques: a Parkinsonian tremor and volition (paper 003 Protocol C).
    ``reference``: the displayed desired
    crank angle (only its velocity is used; default none: no volition); ``tremor`` amplitudes (N m)
    by ``<joint>_<side>``; ``frequency`` (Hz); ``volition`` = ``{"k_p": N m s/rad, "k_i": N m/rad,
    "tau_h": s, "max": N m}`` (default off); ``displayed`` the side whose cadence the rider sees;
    ``t_on`` (s)."""

    name = "rider"
    signal_names = ("effort", "cadence_error_rpm")
    outputs = tuple(f"rider_{j}_{x}" for x in SIDES for j in JOINTS)
    kernel = staticmethod(rider)

    def __init__(
        self,
        reference: Trajectory | None = None,
        tremor: Mapping[str, float] | None = None,
        frequency: float = 5.0,
        volition: Mapping[str, float] | None = None,
        displayed: str = "right",
        t_on: float = 0.0,
    ):
        self.reference = reference
        tremor = dict(tremor or {})
        unknown = set(tremor) - {f"{j}_{x}" for j in JOINTS for x in SIDES}
        if unknown:
            raise ParameterError(
                "tremor",
                sorted(unknown),
                "amplitudes keyed hip_left, knee_left, hip_right, knee_right",
            )
        self.tremor = {k: non_negative(f"tremor.{k}", v) for k, v in tremor.items()}
        self.frequency = positive("frequency", frequency)
        v = dict(volition or {})
        if v and reference is None:
            raise ParameterError(
                "volition", v, "a reference (the displayed desired trajectory) as well"
            )
        self.volition = {
            k: non_negative(f"volition.{k}", v.get(k, d))
            for k, d in (("k_p", 0.0), ("k_i", 0.0), ("tau_h", 0.3), ("max", 20.0))
        }
        if displayed not in SIDES:
            raise ParameterError("displayed", displayed, " or ".join(SIDES))
        self.displayed, self.t_on = displayed, non_negative("t_on", t_on)
        self.p, self.s = [], [0.0, 0.0]

    def bind(self, rig, period: float) -> None:
        """Resolve the crank sensors and tabulate each joint's volition gain T_j / <T^2>
        (rad/rad)."""
        if self.reference is not None:
            self.reference.on_grid(period)
            self.reference_at = self.reference.__call__
        legs = {leg.side: leg for leg in find_legs(rig.model)}
        tables = []
        angles = np.arange(CELLS) * (2.0 * math.pi / CELLS)
        for x in SIDES:
            if x not in legs or len(legs[x].joints) != 2:
                raise ParameterError(
                    "rig", rig.name, "a rig with a hip-knee leg on crank_left and crank_right"
                )
            T = ClosedChain(rig.model, legs[x]).sweep(angles)["T"]
            norm = float(np.mean(T[:, 0] ** 2 + T[:, 1] ** 2))
            tables += [list(T[:, 0] / norm), list(T[:, 1] / norm)]
        vol = self.volition
        self.p = [
            2.0 * math.pi * self.frequency,
            *(self.tremor.get(f"{j}_{x}", 0.0) for x in SIDES for j in JOINTS),
            vol["k_p"],
            vol["k_i"],
            vol["tau_h"],
            vol["max"],
            self.t_on,
            period,
            float(rig.sensor_index(f"crank_{self.displayed}_velocity")),
            float(rig.sensor_index("crank_left_angle")),
            float(rig.sensor_index("crank_right_angle")),
            CELLS / (2.0 * math.pi),
            *tables[0],
            *tables[1],
            *tables[2],
            *tables[3],
        ]
        super().bind(rig, period)

    def reference_at(self, t: float):
        return None

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0, 0.0]
