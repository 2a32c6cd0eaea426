"""The admittance filter of paper 003 (Cousin, Rouse, Dixon 2021, Sec. III-B, eq 10): the admitted
trajectory q_a of one side of the split-crank cycle, driven by its measured interaction torque.

    tau - tau_d = M_d q_a'' + B_d q_a'                                        (10)

tau (N m) is the rider-crank interaction torque the side's power meter measures, tau_d the desired
interaction torque, M_d (N m s^2/rad) and B_d (N m s/rad) the desired inertia and damping. A rider
giving less than tau_d makes the admitted cadence fall (the motor assists), more makes it rise (the
motor resists). The filter is passive for M_d, B_d > 0; the admitted trajectory of both sides is
Xi = (q_a,L + q_a,R) / 2 (Sec. V-B), formed by the motor controller
(:mod:`fesmj.controllers.adaptive_admittance`).

Integration: with f = tau - tau_d held over a step h (the torque is sampled once per control
period), eq (10) is linear and is advanced exactly, with c = B_d / M_d and v_inf = f / B_d:

    q_a'(t + h) = v_inf + (q_a'(t) - v_inf) e^{-c h}
    q_a(t + h)  = q_a(t) + v_inf h + (q_a'(t) - v_inf) (1 - e^{-c h}) / c

so a torque step gives the closed form q_a'(t) = (f / B_d)(1 - e^{-t B_d / M_d}) at every step.
"""

from __future__ import annotations

import math

from fesmj.errors import finite, positive
from fesmj.kernel import Kernel


def admittance_step(p: list[float], s: list[float], tau: float, i: int = 0, j: int = 0) -> float:
    """Kernel of :class:`AdmittanceFilter`: ``p[i:i + 6] = [M_d, B_d, tau_d, h, e^{-c h},
    (1 - e^{-c h}) / c]``, ``s[j:j + 2] = [q_a, q_a']`` (offsets so that a controller can keep
    several filters in its own lists): return q_a'' at the start of the step (eq 10) and advance
    the state by one exact step with ``tau`` held."""
    b_d = p[i + 1]
    f = tau - p[i + 2]
    v = s[j + 1]
    v_inf = f / b_d
    s[j] += v_inf * p[i + 3] + (v - v_inf) * p[i + 5]
    s[j + 1] = v_inf + (v - v_inf) * p[i + 4]
    return (f - b_d * v) / p[i]


class AdmittanceFilter(Kernel):
    """Eq (10) for one side (module docstring): ``M_d``, ``B_d``, ``tau_d`` (N m); state
    ``[q_a, q_a']`` from rest at 0. :meth:`bind` sets the step ``h`` (s)."""

    param_names = ("M_d", "B_d", "tau_d", "h", "decay", "gain")
    state_names = ("q_a", "q_a_dot")
    kernel = staticmethod(admittance_step)

    def __init__(self, M_d: float = 2.0, B_d: float = 1.0, tau_d: float = 0.0):
        self.M_d, self.B_d, self.tau_d = (
            positive("M_d", M_d),
            positive("B_d", B_d),
            finite("tau_d", tau_d),
        )
        self.p = [self.M_d, self.B_d, self.tau_d, 0.0, 1.0, 0.0]
        self.s = [0.0, 0.0]

    def bind(self, h: float) -> None:
        c = self.B_d / self.M_d
        decay = math.exp(-c * positive("h", h))
        self.p[3:] = [h, decay, (1.0 - decay) / c]
        self.reset()

    def reset(self) -> None:
        self.s[:] = [0.0, 0.0]

    def step(self, tau: float) -> float:
        """Advance one step with interaction torque ``tau`` (N m); returns q_a'' at its start."""
        return admittance_step(self.p, self.s, tau)

    def step_response(self, tau: float, t: float) -> tuple[float, float]:
        """Closed form from rest of a constant torque ``tau`` after ``t`` s: ``(q_a, q_a')``."""
        v_inf = (tau - self.tau_d) / self.B_d
        c = self.B_d / self.M_d
        return v_inf * (t - (1.0 - math.exp(-c * t)) / c), v_inf * (1.0 - math.exp(-c * t))
