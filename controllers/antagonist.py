"""Antagonistic biceps/triceps control of paper 000 (Sun, Qiu, Iyer, Dicianno, Sharma): PD with delay
compensation and continuous switching (PD-DC, eqs 10-17) and the PD-A baseline (section V-C).

Sign convention (paper eq 1): ``J q'' + M_e + M_v + d = T_1(t - tau) - T_2(t - tau)`` with T_1 the
*extension* torque and T_2 the *flexion* torque, so the paper's angle q grows with extension. Its
"muscle 1" (switching operator S_1, input v_1, eq 16) is the one whose torque raises q: the triceps
(eq 16 text: "the triceps muscle v_1 ... the biceps muscle v_2"; Fig. 1; eq 18's -Omega_1 u_1 +
Omega_2 u_2 in J e2'). A positive e2 (q behind q_d) gives v = K e2 > 0, S_1 ~ 1: muscle 1 raises q.
What matters physically is not the name but which muscle raises the *measured* angle: ``raises_q``
names that channel (default ``"triceps"``, the paper's convention, which fesmj's ``arm_orthosis``
rig follows: q = 0 at 90 degrees of flexion, positive towards extension). On a rig whose encoder
reads elbow *flexion* (biceps raises q) pass ``raises_q="biceps"``: that is the same controller after
the change of variable q -> -q (e1, e2, v, e_z change sign and S1(-e2) = -S2(e2), so S1 v goes to
the same muscle). With the wrong choice the loop feeds back positively, so :meth:`bind` checks it
against the model's muscle paths when it can.

Velocity: the controllers read e1' from the velocity sensor. Paper 000 differentiates its encoder; on
the rig that is a measurement model on the velocity sensor (:class:`fesmj.parts.sensors.EncoderVelocity`
with the angle sensor as its source), not a part of the controller.

Estimates: :func:`estimates_from_table_i` reads paper 000 Table I (thresholds, saturations, the
averaged EMD) from a participant file's ``[paper.table_I]``; :meth:`PDDC.from_table_i` /
:meth:`PDA.from_table_i` build the controllers with them.

Kernels (:mod:`fesmj.kernel`): :func:`pd_dc` and :func:`pd_a`, sharing the allocation :func:`allocate`
(eqs 16-17).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco

from fesmj.errors import ParameterError, finite, non_negative, positive
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory

_SUBTHRESHOLD = ("deliver", "zero")
_TABLE_I_MUSCLES = ("biceps", "triceps")


def estimates_from_table_i(participant, delay: bool = True) -> dict[str, Any]:
    """Paper 000 Table I's identified estimates for ``participant`` (a :class:`~fesmj.Participant`
    whose file has a ``[paper.table_I]`` table, e.g. arm_orthosis S1-S4), as constructor keywords:
    ``thresholds`` and ``saturations`` (us, by channel ``biceps`` / ``triceps``, the table's
    ``threshold_<muscle>_us`` and ``saturation_<muscle>_us``) and, with ``delay`` (for :class:`PDDC`),
    ``tau`` (s): the mean of the two single-muscle EMDs ``emd_<muscle>_ms`` -- the controller uses one
    delay (Assumption 3) and "EMD values were averaged and used in the controller"."""
    paper = getattr(participant, "paper", None)
    table = paper.get("table_I") if isinstance(paper, Mapping) else None
    name = getattr(participant, "name", participant)
    if not isinstance(table, Mapping):
        raise ParameterError(
            "participant",
            name,
            "a participant whose file has paper 000's [paper.table_I] (e.g. arm_orthosis S1-S4)",
        )
    keys = [
        f"{what}_{m}_{unit}"
        for m in _TABLE_I_MUSCLES
        for what, unit in (("threshold", "us"), ("saturation", "us"), ("emd", "ms"))
    ]
    missing = [k for k in keys if k not in table]
    if missing:
        raise ParameterError(
            f"participant '{name}' [paper.table_I]", sorted(table), f"the keys {missing}"
        )
    est: dict[str, Any] = dict(
        thresholds={m: float(table[f"threshold_{m}_us"]) for m in _TABLE_I_MUSCLES},
        saturations={m: float(table[f"saturation_{m}_us"]) for m in _TABLE_I_MUSCLES},
    )
    if delay:
        est["tau"] = 0.5 * (
            float(table["emd_biceps_ms"]) / 1000.0 + float(table["emd_triceps_ms"]) / 1000.0
        )
    return est


# ---------------------------------------------------------------- kernels


def allocate(
    s_v: float, threshold: float, saturation: float, inv_span: float, zero: float
) -> tuple[float, float]:
    """Eqs (16)-(17) for one muscle: ``(u_i, pulse width)`` from its share ``s_v = S_i v`` (us), its
    estimated ``threshold`` and ``saturation`` (us), ``inv_span = 1 / (saturation - threshold)`` and
    ``zero`` (nonzero: no pulses while u_i = 0). Part of the kernels :func:`pd_dc` and :func:`pd_a`."""
    pulse = threshold + s_v
    if s_v <= 0.0:
        return 0.0, (0.0 if zero or pulse < 0.0 else pulse)
    if pulse >= saturation:
        return 1.0, saturation
    return s_v * inv_span, pulse


def pd_dc(p, s, t, ref, y, out, sig) -> None:
    """Kernel of :class:`PDDC`: ``p = [K, alpha, beta, kappa, dt, N, th_1, sat_1, 1 / (sat_1 - th_1),
    th_2, sat_2, 1 / (sat_2 - th_2), zero, swap, i_angle, i_velocity]`` (muscle 1 raises q; ``zero``
    1.0 for ``subthreshold="zero"``; ``swap`` 1.0 when the outputs are (muscle 2, muscle 1)),
    ``s = [slot, sum, h_0, ..., h_{N-1}]`` (the last N values of v in a ring, the oldest at ``slot``,
    and their running sum); signals (q_d, error, error_rate, e2, e_z, v, S1, S2, u_out0, u_out1,
    v_out0, v_out1)."""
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


# ---------------------------------------------------------------- controllers


class _AntagonisticPair(JointTracker):
    """What PD-DC and PD-A share: sensors, per-muscle threshold / saturation, eqs (16)-(17).

    Rerun plots (``plot_groups``): S1, S2 and the normalised inputs u_<channel> in "switching", the
    pulse widths sent v_<channel> in "stimulation" beside the stimulator's commanded and delivered
    values, e2, e_z and v in "control" (the class attribute holds the fixed names; the instance adds
    the channel-named ones)."""

    _uses_delay = False
    plot_groups = {"S1": "switching", "S2": "switching", "e2": "control", "v": "control"}

    def __init__(
        self,
        reference: Trajectory,
        *,
        thresholds: Mapping[str, float],
        saturations: Mapping[str, float],
        channels: Sequence[str] = ("biceps", "triceps"),
        raises_q: str = "triceps",
        subthreshold: str = "deliver",
        angle_sensor: str = "elbow_angle",
        velocity_sensor: str = "elbow_velocity",
    ):
        self.reference = reference
        channels = tuple(channels)
        if (
            len(channels) != 2
            or channels[0] == channels[1]
            or not all(isinstance(c, str) for c in channels)
        ):
            raise ParameterError(
                "channels", channels, "two distinct channel names (flexor, extensor)"
            )
        if raises_q not in channels:
            raise ParameterError("raises_q", raises_q, f"one of the channels {channels}")
        if subthreshold not in _SUBTHRESHOLD:
            raise ParameterError(
                "subthreshold", subthreshold, " or ".join(repr(s) for s in _SUBTHRESHOLD)
            )
        for name, table in (("thresholds", thresholds), ("saturations", saturations)):
            if not isinstance(table, Mapping) or set(table) != set(channels):
                raise ParameterError(
                    name, table, f"a mapping with one value (us) per channel {channels}"
                )
        self.thresholds = {c: non_negative(f"thresholds['{c}']", thresholds[c]) for c in channels}
        self.saturations = {}
        for c in channels:
            sat = finite(f"saturations['{c}']", saturations[c])
            if sat <= self.thresholds[c]:
                raise ParameterError(
                    f"saturations['{c}']",
                    saturations[c],
                    f"> thresholds['{c}'] ({self.thresholds[c]:g})",
                )
            self.saturations[c] = sat
        self.outputs, self.units = channels, "us"
        self.raises_q, self.subthreshold = raises_q, subthreshold
        self.angle_sensor, self.velocity_sensor = angle_sensor, velocity_sensor
        # muscle 1 of the paper (S1, v_1: raises q) and muscle 2 (S2, v_2), and where they go in the outputs
        m1 = channels.index(raises_q)
        self._swap = m1 == 1  # outputs are (muscle 2, muscle 1)
        c1, c2 = channels[m1], channels[1 - m1]
        self._th1, self._sat1 = self.thresholds[c1], self.saturations[c1]
        self._th2, self._sat2 = self.thresholds[c2], self.saturations[c2]
        self._inv1, self._inv2 = 1.0 / (self._sat1 - self._th1), 1.0 / (self._sat2 - self._th2)
        self._zero = subthreshold == "zero"
        self.plot_groups = {
            **type(self).plot_groups,
            **{f"u_{c}": "switching" for c in channels},
            **{f"v_{c}": "stimulation" for c in channels},
        }
        self.p, self.s = [], []

    @classmethod
    def from_participant(
        cls,
        reference: Trajectory,
        participant,
        *,
        channels: Sequence[str] = ("biceps", "triceps"),
        **options,
    ):
        """The controller with thresholds, saturations (and for PD-DC the delay, the mean of the two
        muscles' EMDs) set to the virtual participant's own values, i.e. perfect identification."""
        est: dict[str, object] = dict(
            thresholds={c: participant.muscles[c]["threshold"] for c in channels},
            saturations={c: participant.muscles[c]["saturation"] for c in channels},
        )
        if cls._uses_delay:
            est["tau"] = sum(participant.muscles[c]["emd"] for c in channels) / len(channels)
        est.update(options)
        return cls(reference, channels=channels, **est)

    @classmethod
    def from_table_i(cls, reference: Trajectory, participant, **options):
        """The controller with paper 000 Table I's estimates for ``participant`` (what the paper's
        identification found: :func:`estimates_from_table_i`); ``options`` are the gains and may
        override any estimate. Channels ``biceps`` and ``triceps``."""
        return cls(
            reference, **(estimates_from_table_i(participant, delay=cls._uses_delay) | options)
        )

    def _names(self, *head: str) -> tuple[str, ...]:
        c = self.outputs
        return (*head, f"u_{c[0]}", f"u_{c[1]}", f"v_{c[0]}", f"v_{c[1]}")

    def _allocation(self) -> list[float]:
        """The allocation part of ``p``: ``[th_1, sat_1, 1 / span_1, th_2, sat_2, 1 / span_2, zero, swap]``."""
        return [
            self._th1,
            self._sat1,
            self._inv1,
            self._th2,
            self._sat2,
            self._inv2,
            1.0 if self._zero else 0.0,
            1.0 if self._swap else 0.0,
        ]

    def bind(self, rig, period: float) -> None:
        super().bind(rig, period)
        self._check_direction(rig)

    def _check_direction(self, rig) -> None:
        """On a MuJoCo model, check that ``raises_q`` is right: a muscle pulls its tendon shorter, so it
        raises the joint angle q iff its actuator length falls as q grows (dL/dq < 0). Checked by a
        central difference at q = q_d(0) (the other joints at the ``home`` keyframe), when the angle
        sensor is a ``jointpos`` sensor and both channels are actuators of the same names; skipped
        otherwise (e.g. channels mapped to differently named muscles, or a test rig without a model)."""
        model = getattr(rig, "model", None)
        if (
            not isinstance(model, mujoco.MjModel)
            or model.sensor_type[self.iq] != mujoco.mjtSensor.mjSENS_JOINTPOS
        ):
            return
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, c) for c in self.outputs]
        if min(ids) < 0:
            return
        data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, data, key)
        adr = int(model.jnt_qposadr[model.sensor_objid[self.iq]])
        q0, h = float(self.reference(0.0)[0]), 1e-5
        lengths = []
        for q in (q0 - h, q0 + h):
            data.qpos[adr] = q
            mujoco.mj_forward(model, data)
            lengths.append([float(data.actuator_length[i]) for i in ids])
        raises = [c for c, a, b in zip(self.outputs, *lengths) if b < a]
        if raises != [self.raises_q]:
            what = (
                f"the muscle of '{raises[0]}'"
                if len(raises) == 1
                else f"{len(raises)} of the channels {self.outputs}"
            )
            raise ParameterError(
                "raises_q",
                self.raises_q,
                f"the channel whose muscle raises '{self.angle_sensor}': on this model {what} "
                f"raises it (tendon length vs q at q = {q0:g} rad)",
            )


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
    it recruits nothing by eq (17): the paper's analysis (eqs 19-20) writes -Omega_1 u_1 + Omega_2 u_2
    = -v Omega as if u_i = S_i v / span_i were not clipped at 0, which the clipped share violates by
    at most that amount.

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
    thresholds, saturations, ``subthreshold`` and the output mapping as in :class:`PDDC`.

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
