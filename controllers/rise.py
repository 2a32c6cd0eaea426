"""RISE: robust integral of the sign of the error (paper 002, Sharma et al. 2009, eq 22)."""

from __future__ import annotations

from fesmj.errors import non_negative, positive
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory


def rise(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`RISE`: ``p = [ks + 1, alpha1, alpha2, beta, dt, i_angle, i_velocity,
    nu0]``, ``s = [integral, e2(0), started]``; signals (q_d, error, e2, integral, output)."""
    k, alpha1, alpha2, beta, dt, iq, iv, nu0 = p
    integral, e2_0, started = s
    qd, qd_dot, _ = ref
    e1 = qd - y[int(iq)]
    e2 = (qd_dot - y[int(iv)]) + alpha1 * e1
    if not started:
        e2_0 = s[1] = e2
        integral = nu0
        s[2] = 1.0
    v = k * (e2 - e2_0) + integral
    sig[:] = (qd, e1, e2, integral, v)
    sign = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
    s[0] = integral + (k * alpha2 * e2 + beta * sign) * dt
    out[0] = v


class RISE(JointTracker):
    """Continuous RISE stimulation control, paper 002 eqs (7), (8) and (22):

        e1 = q_d - q                                   (7)
        e2 = e1' + alpha1 e1                           (8)
        V(t) = (ks + 1) e2(t) - (ks + 1) e2(0)
               + integral_0^t [(ks + 1) alpha2 e2(s) + beta sgn(e2(s))] ds        (22)

    e1' = q_d' - q' uses the velocity sensor; the acceleration-dependent filtered error r of eq (9)
    is not needed (as in the paper). The integral is advanced once per control period with the
    rectangle rule (V at t uses the integrand up to t - dt), and e2(0) is the value at the first
    call after :meth:`reset`. The integral starts at ``nu0`` (stimulator units, default 0):
    V(0) = nu0, the "nu(0) = nu0 ... user-defined initial voltage" of the same lab's RISE in
    paper 004 (eq 4-25); nu0 = 0 is eq (22)'s V(0) = 0. Since the integral is V's only state, a
    start at nu0 is the same as stimulating nu0 + V(eq 22): the leg scenarios set nu0 to the leg's
    recruitment threshold (:mod:`fesmj.scenarios.leg.tracking` says why). Gains: ``ks`` (stimulator
    units per rad/s, entering as ks + 1), ``alpha1`` (1/s), ``alpha2`` (1/s), ``beta`` (units/s);
    paper 002 gives none (eq 24 bounds beta from below). Kernel: :func:`rise`.
    """

    name = "rise"
    signal_names = ("q_d", "error", "e2", "integral", "output")
    state_names = ("integral", "e2_initial", "started")
    kernel = staticmethod(rise)

    def __init__(
        self,
        reference: Trajectory,
        ks: float,
        alpha1: float,
        alpha2: float,
        beta: float,
        *,
        channel: str = "quadriceps",
        units: str = "mA",
        angle_sensor: str = "knee_angle",
        velocity_sensor: str = "knee_velocity",
        nu0: float = 0.0,
    ):
        self.reference = reference
        self.ks, self.alpha1 = positive("ks", ks), positive("alpha1", alpha1)
        self.alpha2, self.beta = positive("alpha2", alpha2), positive("beta", beta)
        self.nu0 = non_negative("nu0", nu0)
        self.outputs, self.units = (channel,), units
        self.angle_sensor, self.velocity_sensor = angle_sensor, velocity_sensor
        self.p, self.s = [], [0.0, 0.0, 0.0]

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)
        self.p = [
            self.ks + 1.0,
            self.alpha1,
            self.alpha2,
            self.beta,
            period,
            float(self.iq),
            float(self.iv),
            self.nu0,
        ]

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0, 0.0, 0.0]
