"""PD with the ad hoc switched mapping (PD-A), the baseline of paper 000 (Sun, Qiu, Iyer, Dicianno,
Sharma) section V-C: the controller :class:`PDA` and its kernel :func:`pd_a`, PD-DC
(:mod:`fesmj.controllers.pd_dc`, eqs 10-17) without delay compensation and with a hard switch;
the allocation (eqs 16-17) to the antagonistic pair is shared
(:mod:`fesmj.controllers.antagonistic_pair`, which also gives the sign convention).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from fesmj.controllers.antagonistic_pair import _AntagonisticPair, allocate
from fesmj.errors import non_negative
from fesmj.parts.trajectories import Trajectory


def pd_a(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`PDA`: ``p = [K, alpha, th_1, sat_1, 1 / (sat_1 - th_1), th_2, sat_2,
    1 / (sat_2 - th_2), zero, swap, i_angle, i_velocity]`` (as :func:`pd_dc`), no state; signals
    (q_d, error, error_rate, e2, v, S1, S2, u_out0, u_out1, v_out0, v_out1)."""
    qd = ref[0]
    e1 = qd - y[int(p[10])]
    e1_dot = ref[1] - y[int(p[11])]
    e_ii = p[1] * e1 + e1_dot
    v = p[0] * e_ii
    if e_ii > 0.0:
        s1, s2 = 1.0, 0.0
    elif e_ii < 0.0:
        s1, s2 = 0.0, -1.0
    else:
        s1, s2 = 0.0, 0.0
    u1, v1 = allocate(s1 * v, p[2], p[3], p[4], p[8])
    u2, v2 = allocate(s2 * v, p[5], p[6], p[7], p[8])
    if p[9]:
        sig[:] = (qd, e1, e1_dot, e_ii, v, s1, s2, u2, u1, v2, v1)
        out[0], out[1] = v2, v1
    else:
        sig[:] = (qd, e1, e1_dot, e_ii, v, s1, s2, u1, u2, v1, v2)
        out[0], out[1] = v1, v2


class PDA(_AntagonisticPair):
    """PD with the ad hoc switched mapping (PD-A), the baseline of paper 000 section V-C:

        e1   = q_d - q                                   (10)  rad
        e_II = alpha e1 + e1'                                  rad/s
        v    = K e_II                                          us
        S1   = 1 if e_II > 0, 0 if e_II < 0;   S2 = 0 if e_II > 0, -1 if e_II < 0
        v_i  = S_i v + V_i,thresh, normalised as in (16)-(17)

    i.e. positive v drives muscle 1 (``raises_q``, the triceps in the paper's convention), negative
    v muscle 2, the other one sits at its threshold; no delay compensation. At e_II = 0 (v = 0,
    left open by the paper) S1 = S2 = 0. This is PD-DC with beta = 0 and kappa -> infinity. Units,
    thresholds, saturations, ``subthreshold`` and the output mapping as in
    :class:`fesmj.controllers.pd_dc.PDDC`.

    Signals: q_d, error (e1), error_rate (e1'), e2 (= e_II), v, S1, S2, u_<channel>, v_<channel>.
    Stateless. Kernel: :func:`pd_a`.
    """

    name = "pd-a"
    kernel = staticmethod(pd_a)

    def __init__(
        self,
        reference: Trajectory,
        K: float,
        alpha: float,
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
        self.signal_names = self._names("q_d", "error", "error_rate", "e2", "v", "S1", "S2")

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)
        self.p = [self.K, self.alpha, *self._allocation(), float(self.iq), float(self.iv)]
