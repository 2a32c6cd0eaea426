"""RISE with channel transitions for asynchronous stimulation (paper 004 Ch. 4, Downey 2015)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from fesmj.errors import ParameterError, non_negative, positive
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory


def async_rise(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`AsyncRISE`: ``p = [ks + 1, alpha1, alpha2, beta, dt, i_angle, i_velocity,
    n_channels, slot, transition, nu0]``, ``s = [nu, e2(0), started]``; signals (q_d, error, e2, nu,
    output, channel, chi)."""
    k, alpha1, alpha2, beta, dt, iq, iv, n, slot, transition, nu0 = p
    qd, qd_dot, _ = ref
    e1 = qd - y[int(iq)]  # (4-9)
    e2 = (qd_dot - y[int(iv)]) + alpha1 * e1  # (4-10)
    if not s[2]:
        s[0], s[1], s[2] = nu0, e2, 1.0
    nu = s[0]
    v = k * (e2 - s[1]) + nu  # (4-24)
    sign = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
    s[0] = nu + (k * alpha2 * e2 + beta * sign) * dt  # (4-25), rectangle rule
    nc = int(n)
    m = (
        math.floor((t + transition) / slot + 1e-9) if nc > 1 else 0
    )  # switching time t_m = m slot - transition
    since = t + transition - m * slot
    chi = (
        0.5 * (1.0 + math.cos(math.pi * since / transition))
        if nc > 1 and since < transition
        else 0.0
    )  # (4-16)
    new = m % nc
    for c in range(nc):
        out[c] = 0.0
    out[new] = (1.0 - chi) * v  # (4-15)
    if chi > 0.0:
        out[(m - 1) % nc] += chi * v
    sig[:] = (qd, e1, e2, nu, v, float(new + 1), chi)


class AsyncRISE(JointTracker):
    """RISE tracking of the knee with the input switched between stimulation channels, paper 004
    Ch. 4:

        e1 = q_d - q                                              (4-9)
        e2 = e1' + alpha1 e1                                      (4-10)
        V = (ks + 1)(e2 - e2(0)) + nu                             (4-24)
        nu' = (ks + 1) alpha2 e2 + beta sgn(e2),  nu(0) = nu0     (4-25)
        V_i = chi V,  V_j = (1 - chi) V                           (4-15)

    V is the pulse width (us; current and frequency fixed, Remark 4.3). The switching signal sigma
    follows the interleaving of the ``channels`` (pulsing at ``frequency`` Hz each, at even phases):
    the switch to channel m mod n happens at t_m = m / (n f) - Delta t, and over the transition
    [t_m, t_m + Delta t) the input moves from the old channel to the new one with chi =
    (1 + cos(omega (t - t_m))) / 2 on the old and 1 - chi on the new, omega = pi / Delta t: eq
    (4-16)'s odd and even branches, which alternate the roles of the two channels of a switch. So
    each transition ends exactly at the new channel's pulse, which the stimulator latches at the
    full V: with pulses (rather than the continuous voltage of the analysis) the blending shapes the
    recorded channel inputs, not the delivered pulse widths. ``transition`` Delta t (s) must be
    shorter than one slot 1 / (n f) less a control period (Property 1; paper 004 suggests below one
    1/64 s slot). One channel: conventional stimulation, RISE without switching (chi = 0).

    Gains: ``ks`` (us per rad/s, entering as ks + 1), ``alpha1`` > 1/2, ``alpha2`` > 1 (1/s, the
    conditions (4-27)), ``beta`` (us/s), ``nu0`` (us). The integral is advanced once per control
    period with the rectangle rule (as :class:`~fesmj.controllers.RISE`). Kernel:
    :func:`async_rise`.
    """

    name = "async-rise"
    signal_names = ("q_d", "error", "e2", "nu", "output", "channel", "chi")
    plot_groups = {"channel": "stimulation", "chi": "stimulation", "nu": "control"}
    state_names = ("nu", "e2_initial", "started")
    kernel = staticmethod(async_rise)

    def __init__(
        self,
        reference: Trajectory,
        ks: float,
        alpha1: float,
        alpha2: float,
        beta: float,
        *,
        nu0: float = 0.0,
        channels: Sequence[str] = ("ch1", "ch2", "ch3", "ch4"),
        frequency: float = 16.0,
        transition: float = 0.005,
        units: str = "us",
        angle_sensor: str = "knee_angle",
        velocity_sensor: str = "knee_velocity",
    ):
        self.reference = reference
        self.ks, self.alpha1 = positive("ks", ks), positive("alpha1", alpha1)
        self.alpha2, self.beta = positive("alpha2", alpha2), positive("beta", beta)
        self.nu0 = non_negative("nu0", nu0)
        if isinstance(channels, str) or not channels:
            raise ParameterError("channels", channels, "a non-empty list of stimulator channels")
        self.outputs, self.units = tuple(channels), units
        self.frequency, self.transition = (
            positive("frequency", frequency),
            positive("transition", transition),
        )
        self.angle_sensor, self.velocity_sensor = angle_sensor, velocity_sensor
        self.p, self.s = [], [0.0, 0.0, 0.0]

    @property
    def slot(self) -> float:
        """s: one channel's share of the interleaving period, 1 / (n f)."""
        return 1.0 / (len(self.outputs) * self.frequency)

    def bind(self, rig, period: float) -> None:
        if len(self.outputs) > 1 and not self.transition < self.slot - period + 1e-12:
            raise ParameterError(
                "transition",
                self.transition,
                f"< one slot ({self.slot:g} s) less a control period ({period:g} s)",
            )
        super().bind(rig, period)
        self.p = [
            self.ks + 1.0,
            self.alpha1,
            self.alpha2,
            self.beta,
            period,
            float(self.iq),
            float(self.iv),
            float(len(self.outputs)),
            self.slot,
            self.transition,
            self.nu0,
        ]

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0, 0.0, 0.0]
