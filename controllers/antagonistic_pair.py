"""The antagonistic biceps/triceps pair of paper 000 (Sun, Qiu, Iyer, Dicianno, Sharma), shared by
its two controllers, PD-DC (:mod:`fesmj.controllers.pd_dc`, eqs 10-17) and PD-A
(:mod:`fesmj.controllers.pd_a`, section V-C): which muscle raises the angle, the per-muscle
threshold / saturation estimates of Table I, and the allocation of the command to the two muscles
(eqs 16-17).

Sign convention (paper eq 1): ``J q'' + M_e + M_v + d = T_1(t - tau) - T_2(t - tau)`` with T_1 the
*extension* torque and T_2 the *flexion* torque, so the paper's angle q grows with extension. Its
"muscle 1" (switching operator S_1, input v_1, eq 16) is the one whose torque raises q: the triceps
(eq 16 text: "the triceps muscle v_1 ... the biceps muscle v_2"; Fig. 1; eq 18's -Omega_1 u_1 +
Omega_2 u_2 in J e2'). A positive e2 (q behind q_d) gives v = K e2 > 0, S_1 ~ 1: muscle 1 raises q.
What matters physically is not the name but which muscle raises the *measured* angle: ``raises_q``
names that channel (default ``"triceps"``, the paper's convention, which fesmj's ``arm_orthosis``
rig follows: q = 0 at 90 degrees of flexion, positive towards extension). On a rig whose encoder
reads elbow *flexion* (biceps raises q) pass ``raises_q="biceps"``: that is the same controller
after the change of variable q -> -q (e1, e2, v, e_z change sign and S1(-e2) = -S2(e2), so S1 v
goes to the same muscle). With the wrong choice the loop feeds back positively, so
:meth:`_AntagonisticPair.bind` checks it against the model's muscle paths when it can.

Velocity: the controllers read e1' from the velocity sensor. Paper 000 differentiates its encoder;
on the rig that is a measurement model on the velocity sensor
(:class:`fesmj.parts.sensors.EncoderVelocity` with the angle sensor as its source), not a part of
the controller.

Estimates: :func:`estimates_from_table_i` reads paper 000 Table I (thresholds, saturations, the
averaged EMD) from a participant file's ``[paper.table_I]``;
:meth:`fesmj.controllers.pd_dc.PDDC.from_table_i` / :meth:`fesmj.controllers.pd_a.PDA.from_table_i`
build the controllers with them.

Kernels (:mod:`fesmj.kernel`): :func:`fesmj.controllers.pd_dc.pd_dc` and
:func:`fesmj.controllers.pd_a.pd_a`, sharing the allocation :func:`allocate` (eqs 16-17).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco

from fesmj.errors import ParameterError, finite, non_negative
from fesmj.parts.controller import JointTracker
from fesmj.parts.trajectories import Trajectory

_SUBTHRESHOLD = ("deliver", "zero")
_TABLE_I_MUSCLES = ("biceps", "triceps")


def estimates_from_table_i(participant, delay: bool = True) -> dict[str, Any]:
    """Paper 000 Table I's identified estimates for ``participant`` (a :class:`~fesmj.Participant`
    whose file has a ``[paper.table_I]`` table, e.g. arm_orthosis S1-S4), as constructor keywords:
    ``thresholds`` and ``saturations`` (us, by channel ``biceps`` / ``triceps``, the table's
    ``threshold_<muscle>_us`` and ``saturation_<muscle>_us``) and, with ``delay`` (for
    :class:`fesmj.controllers.pd_dc.PDDC`), ``tau`` (s): the mean of the two single-muscle EMDs
    ``emd_<muscle>_ms`` -- the controller uses one delay (Assumption 3) and "EMD values were
    averaged and used in the controller"."""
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
    ``zero`` (nonzero: no pulses while u_i = 0). Part of the kernels
    :func:`fesmj.controllers.pd_dc.pd_dc` and :func:`fesmj.controllers.pd_a.pd_a`."""
    pulse = threshold + s_v
    if s_v <= 0.0:
        return 0.0, (0.0 if zero or pulse < 0.0 else pulse)
    if pulse >= saturation:
        return 1.0, saturation
    return s_v * inv_span, pulse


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
        # muscle 1 of the paper (S1, v_1: raises q) and muscle 2 (S2, v_2), and where they go in
        # the outputs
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
        """The allocation part of ``p``:
        ``[th_1, sat_1, 1 / span_1, th_2, sat_2, 1 / span_2, zero, swap]``."""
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
        """On a MuJoCo model, check that ``raises_q`` is right: a muscle pulls its tendon shorter,
        so it raises the joint angle q iff its actuator length falls as q grows (dL/dq < 0). Checked
        by a central difference at q = q_d(0) (the other joints at the ``home`` keyframe), when the
        angle sensor is a ``jointpos`` sensor and both channels are actuators of the same names;
        skipped otherwise (e.g. channels mapped to differently named muscles, or a test rig without
        a model)."""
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
        raises = [c for c, a, b in zip(self.outputs, *lengths, strict=True) if b < a]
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
