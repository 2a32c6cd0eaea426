"""Paper 001's PD + feedforward NN baseline (Wang et al. 2013; the third set of experiments of
paper 001 section 6, Table 5), with paper 001's output mapping (see
:meth:`fesmj.controllers.pd.PD.normalised`)."""

from __future__ import annotations

from fesmj.controllers.fatigue_compensation import (
    NNWeights,
    _check_nn,
    _check_stimulation_range,
    initial_weights,
    nn_step,
)
from fesmj.controllers.pd import PD
from fesmj.errors import ParameterError, non_negative, positive
from fesmj.parts.trajectories import Trajectory

_INPUTS = 4  # y_d = [1, q_d, q_d', q_d'']


def pd_nn(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`PDNN`: ``p = [kp, kd, offset, low, high, i_angle, i_velocity, alpha,
    v_max_hat - v_min_hat, gamma_w dt, gamma_u dt, w_bound, u_bound, hidden]`` (the first seven as
    :func:`~fesmj.controllers.pd.pd`), ``s = [U_hat (4 x hidden, row-major), W_hat (hidden + 1)]``;
    signals (q_d, error, error_rate, S_hat, W_norm, U_norm, output)."""
    qd, qd_dot, qd_ddot = ref[0], ref[1], ref[2]
    e = qd - y[int(p[5])]
    e_dot = qd_dot - y[int(p[6])]
    r = e_dot + p[7] * e
    S_ff, W_norm, U_norm = nn_step(
        s,
        0,
        _INPUTS,
        int(p[13]),
        (0.5, 0.5 * qd, 0.5 * qd_dot, 0.5 * qd_ddot),
        p[9] * r,
        p[10] * r,
        p[11],
        p[12],
    )
    v = p[2] + p[0] * e + p[1] * e_dot + p[8] * S_ff
    v = p[3] if v < p[3] else (p[4] if v > p[4] else v)
    sig[:] = (qd, e, e_dot, S_ff, W_norm, U_norm, v)
    out[0] = v


class PDNN(NNWeights, PD):
    """PD + feedforward NN (Wang et al. 2013), the baseline of paper 001's third set of experiments:

        u = Kp e + Kd e' + S_ff,     S_ff = W_hat^T sigma(U_hat^T y_d),
        y_d = [1, q_d, q_d', q_d'']
        W_hat' = proj(Gamma_1 sigma_hat r),   U_hat' = proj(Gamma_2 y_d (sigma_hat'^T W_hat r)^T)
        r = e' + alpha e    (alpha = Kp / Kd by default, so that Kp e + Kd e' = Kd r)
        v = Delta_v u + v_min, saturated to [v_min, v_max]       (the mapping of paper 001 eq 34)

    Paper 001 only says "a PD type controller augmented with a feedforward NN (Wang et al., 2013)"
    whose inverse-optimal design yields a PD + NN law; it gives neither the NN nor its gains. The
    structure here is the feedforward NN of that group's NMES work (Sharma et al. 2012, Wang et al.
    2013): a three-layer NN of the *desired* trajectory only (so it is a learned feedforward, not
    feedback), online projection-based updates driven by the filtered error. Everything about the NN
    is shared with :class:`~fesmj.controllers.fatigue_compensation.FatigueCompensation` (sigmoid
    hidden layer with a bias unit, ``hidden`` neurons, W_hat(0) = 0 and U_hat(0) uniform in
    [-init_scale, init_scale] from ``seed``, scalar Gammas, explicit Euler step per control period
    followed by the Frobenius-ball projections ``||W_hat|| <= w_bound``, ``||U_hat|| <= u_bound``).
    ``W_norm`` and ``U_norm`` are recorded after the update at ``t``. Defaults gamma_w = 0.05,
    gamma_u = 0.01, w_bound = 2: on the virtual subject1-rl (0-45 deg, 2 s) gamma_w from 0.02 to 0.1
    gives the same 6.0-6.2 deg RMS over 30 s, 0.3 already oscillates (8.7 deg). Wang et al.'s paper
    itself is not in the project's sources: this is a reading of paper 001's description, not a
    transcription of their equations.

    Kernel :func:`pd_nn`, the NN step :func:`~fesmj.controllers.fatigue_compensation.nn_step` shared
    with FC; state ``s``: U_hat (4 x hidden, row-major) then W_hat (hidden + 1), shown as arrays by
    :attr:`U` and :attr:`W`.
    """

    name = "pd-nn"
    nn_offset, nn_inputs = 0, _INPUTS
    signal_names = ("q_d", "error", "error_rate", "S_hat", "W_norm", "U_norm", "output")
    kernel = staticmethod(pd_nn)

    def __init__(
        self,
        reference: Trajectory,
        kp: float,
        kd: float,
        *,
        v_min_hat: float,
        v_max_hat: float,
        alpha: float | None = None,
        hidden: int = 10,
        gamma_w: float = 0.05,
        gamma_u: float = 0.01,
        w_bound: float = 2.0,
        u_bound: float = 20.0,
        init_scale: float = 1.0,
        seed: int = 0,
        channel: str = "quadriceps",
        units: str = "mA",
        angle_sensor: str = "knee_angle",
        velocity_sensor: str = "knee_velocity",
    ):
        v_min_hat, v_max_hat = _check_stimulation_range(v_min_hat, v_max_hat)
        self._span = v_max_hat - v_min_hat
        super().__init__(
            reference,
            non_negative("kp", kp) * self._span,
            non_negative("kd", kd) * self._span,
            v_min_hat,
            limits=(v_min_hat, v_max_hat),
            channel=channel,
            units=units,
            angle_sensor=angle_sensor,
            velocity_sensor=velocity_sensor,
        )
        if alpha is None:
            if self.kd <= 0.0:
                raise ParameterError(
                    "alpha", alpha, "> 0, given explicitly when kd = 0 (the default is Kp / Kd)"
                )
            alpha = self.kp / self.kd
        self.alpha = positive("alpha", alpha)
        (
            self.hidden,
            self.gamma_w,
            self.gamma_u,
            self.w_bound,
            self.u_bound,
            self.init_scale,
            self.seed,
        ) = _check_nn(hidden, gamma_w, gamma_u, w_bound, u_bound, init_scale, seed)
        self.s = [0.0] * (_INPUTS * self.hidden + self.hidden + 1)

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)  # p[:7]: PD's [kp, kd, offset, low, high, i_angle, i_velocity]
        self.p = [
            *self.p,
            self.alpha,
            self._span,
            self.gamma_w * period,
            self.gamma_u * period,
            self.w_bound,
            self.u_bound,
            float(self.hidden),
        ]

    def reset(self) -> None:
        super().reset()
        U, W = initial_weights(
            self.seed, _INPUTS, self.hidden, self.init_scale, self.u_bound, self.w_bound
        )
        self.s[:] = [*U.ravel().tolist(), *W.tolist()]
