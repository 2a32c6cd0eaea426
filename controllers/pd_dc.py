"""PD with delay compensation and continuous switching (PD-DC) of paper 000 (Sun, Qiu, Iyer,
Dicianno, Sharma), eqs (10)-(17): the controller :class:`PDDC` and its kernel :func:`pd_dc`. The
delay compensation is the integral e_z of the last tau of commands (eq 12) in the error e2 (eq 11);
the continuous switching S1, S2 (eq 15) and the allocation (eqs 16-17) to the antagonistic pair are
shared with PD-A (:mod:`fesmj.controllers.antagonistic_pair`, which also gives the sign convention).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from fesmj.controllers.antagonistic_pair import _AntagonisticPair, allocate
from fesmj.errors import ParameterError, non_negative, positive
from fesmj.parts.trajectories import Trajectory


def pd_dc(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`PDDC`: ``p = [K, alpha, beta, kappa, dt, N, th_1, sat_1,
    1 / (sat_1 - th_1), th_2, sat_2, 1 / (sat_2 - th_2), zero, swap, i_angle, i_velocity]`` (muscle
    1 raises q; ``zero`` 1.0 for ``subthreshold="zero"``; ``swap`` 1.0 when the outputs are
    (muscle 2, muscle 1)), ``s = [slot, sum, h_0, ..., h_{N-1}]`` (the last N values of v in a
    ring, the oldest at ``slot``, and their running sum); signals (q_d, error, error_rate, e2, e_z,
    v, S1, S2, u_out0, u_out1, v_out0, v_out1)."""
    qd = ref[0]
    e1 = qd - y[int(p[14])]
    e1_dot = ref[1] - y[int(p[15])]
    e_z = s[1] * p[4]
    e2 = e1_dot + p[1] * e1 - p[2] * e_z
    v = p[0] * e2
    th = math.tanh(p[3] * e2)
    s1, s2 = 0.5 * (1.0 + th), -0.5 * (1.0 - th)
    u1, v1 = allocate(s1 * v, p[6], p[7], p[8], p[12])
    u2, v2 = allocate(s2 * v, p[9], p[10], p[11], p[12])
    n = int(p[5])
    if n:
        i = int(s[0])
        s[1] += v - s[2 + i]
        s[2 + i] = v
        i += 1
        if i == n:
            i = 0
            s[1] = math.fsum(s[2 : 2 + n])  # exact re-sum once per wrap: rounding cannot accumulate
        s[0] = float(i)
    if p[13]:
        sig[:] = (qd, e1, e1_dot, e2, e_z, v, s1, s2, u2, u1, v2, v1)
        out[0], out[1] = v2, v1
    else:
        sig[:] = (qd, e1, e1_dot, e2, e_z, v, s1, s2, u1, u2, v1, v2)
        out[0], out[1] = v1, v2


class PDDC(_AntagonisticPair):
    """PD with delay compensation and continuous switching (PD-DC), paper 000 eqs (10)-(17):

        e1  = q_d - q                                                 (10)  rad
        e2  = e1' + alpha e1 - beta e_z                               (11)  rad/s
        e_z = integral_{t - tau}^{t} v(theta) d theta                 (12)  us s
        v   = K e2,   K = K1 + K2 + K3                                (13), (14)  us
        S1  = (1 + tanh(kappa e2)) / 2  in [0, 1]
        S2  = -(1 - tanh(kappa e2)) / 2 in [-1, 0]                    (15)
        v_i = S_i v + V_i,thresh                                      (16)  us
        u_i = 0 if v_i <= V_i,thresh;  S_i v / (V_i,sat - V_i,thresh);  1 if v_i >= V_i,sat   (17)

    e1' = q_d' - q' uses the velocity sensor. Units: ``K`` us per rad/s, ``alpha`` 1/s, ``beta``
    rad/s per (us s) -- by eq (23) beta estimates Omega / J, the angular acceleration per us of
    stimulation above threshold --, ``kappa`` s/rad (1 / the e2 width of the switch), ``tau`` s
    (the EMD estimate), thresholds / saturations us (the participant's *estimated* recruitment).
    K1, K2, K3 exist only for the stability analysis (36); one gain ``K`` is implemented.

    **Muscles.** Muscle 1 (S1, v_1) is the channel ``raises_q``; the other is muscle 2. S1 + S2 =
    tanh(kappa e2) and S1 - S2 = 1, so for v > 0 muscle 1 gets S1 v >= 0 and muscle 2 gets
    S2 v <= 0 (below its threshold: u_2 = 0), and for v < 0 the reverse. The "wrong-sign" share
    S_i v < 0 is at most 0.14 K / kappa us below threshold (max of x (1 - tanh x) / 2 at x ~ 0.64),
    it recruits nothing by eq (17): the paper's analysis (eqs 19-20) writes
    -Omega_1 u_1 + Omega_2 u_2 = -v Omega as if u_i = S_i v / span_i were not clipped at 0, which
    the clipped share violates by at most that amount.

    **Eq (17)** is the estimated recruitment curve (8) evaluated at the allocated v_i; the paper's
    middle branch "S_i v_i / (V_sat - V_thresh)" reads as S_i v / (...) = (v_i - V_thresh) / (...)
    (the form eq 20 uses). The pulse width delivered is its inverse, V_thresh + u_i (V_sat -
    V_thresh) = v_i, clipped at the saturation (nothing more is recruited above it, eq 17).
    Where u_i = 0 the inverse is not unique: ``subthreshold="deliver"`` (default) sends v_i as eq
    (16) gives it, clipped at 0, so the idle muscle sits at (or a little under) its estimated
    threshold -- the continuous engagement of both muscles of section V-D; ``"zero"`` sends no
    pulses while u_i = 0. They differ only when the estimated threshold differs from the true one.
    Outputs are always in [0, V_i,sat].

    **e_z (12), discretised**: v is held over each control period dt (zero-order hold), so the
    integral over (t - N dt, t] is exactly ``dt * (v_{k-1} + ... + v_{k-N})``, the last
    ``N = round(tau / dt)`` commands *before* the current one (v_k = K e2_k needs e_z first; it
    acts on [t, t + dt)). v before the first call after :meth:`reset` is 0. The window sum is kept
    in a ring buffer in the state ``s`` with a running sum, re-summed exactly (``math.fsum``) each
    time the ring wraps, so rounding cannot accumulate; ``s`` has N + 2 values, sized when
    :meth:`bind` knows dt. ``tau = 0`` gives e_z = 0 (PD with switching).
    Substituting (12)-(13) into (11) makes v depend on its own past: v_k = K y_k - K beta dt
    (v_{k-1} + ... + v_{k-N}), y = e1' + alpha e1. Its characteristic polynomial
    z^{N+1} + (c - 1) z^N - c, c = K beta dt, has all roots but z = 1 inside the unit circle iff
    c < 1 (for every N; checked numerically), so :meth:`bind` rejects ``K beta dt >= 1``: the
    controller's own output would oscillate and grow whatever the plant does. (In continuous time
    the loop is stable for every K beta; the bound is the price of the one-period lag of the hold.)

    Signals: q_d, error (e1), error_rate (e1'), e2, e_z, v, S1, S2, u_<channel> (eq 17, normalised)
    and v_<channel> (the pulse width sent, us), channels in output order. Kernel: :func:`pd_dc`.
    """

    name = "pd-dc"
    _uses_delay = True
    plot_groups = {**_AntagonisticPair.plot_groups, "e_z": "control"}
    kernel = staticmethod(pd_dc)

    def __init__(
        self,
        reference: Trajectory,
        K: float,
        alpha: float,
        beta: float,
        kappa: float,
        tau: float,
        *,
        thresholds: Mapping[str, float],
        saturations: Mapping[str, float],
        channels: Sequence[str] = ("biceps", "triceps"),
        raises_q: str = "triceps",
        subthreshold: str = "deliver",
        angle_sensor: str = "elbow_angle",
        velocity_sensor: str = "elbow_velocity",
    ):
        self.K, self.alpha = non_negative("K", K), non_negative("alpha", alpha)
        self.beta, self.kappa = non_negative("beta", beta), positive("kappa", kappa)
        self.tau = non_negative("tau", tau)
        super().__init__(
            reference,
            thresholds=thresholds,
            saturations=saturations,
            channels=channels,
            raises_q=raises_q,
            subthreshold=subthreshold,
            angle_sensor=angle_sensor,
            velocity_sensor=velocity_sensor,
        )
        self.signal_names = self._names("q_d", "error", "error_rate", "e2", "e_z", "v", "S1", "S2")
        self.window = 0  # N, set by bind
        self.s = [0.0, 0.0]

    def bind(self, rig, period: float) -> None:
        self.window = round(self.tau / period)  # N: control periods in the e_z window
        if self.window and self.K * self.beta * period >= 1.0:
            raise ParameterError(
                "beta",
                self.beta,
                f"< 1 / (K dt) = {1.0 / (self.K * period):g} "
                "(the discretised e_z loop of eqs 11-13 diverges for K beta dt >= 1)",
            )
        super().bind(rig, period)
        self.p = [
            self.K,
            self.alpha,
            self.beta,
            self.kappa,
            period,
            float(self.window),
            *self._allocation(),
            float(self.iq),
            float(self.iv),
        ]

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0] * (
            2 + self.window
        )  # slot, sum, then the last N values of v (v = 0 before t = 0)

    @property
    def tau_effective(self) -> float:
        """The window actually integrated, N dt (s): tau rounded to the control period."""
        return self.window * self.dt
