"""A minimal controller for the elbow orthosis (paper 000's rig): PD on the elbow angle, its
output split between the antagonists by sign (positive raises q: the triceps; negative: the
biceps), each mapped onto its recruitment range in pulse width (us). Evaluate it:

    fesmj evaluate examples/controllers/arm_pd.py:ArmPD --rig arm [--param kp=2.0] [--quick]

What the arm's protocols give and read: ``reference`` (a trajectory: ``reference(t)`` returns
``(q_d, q_d', q_d'')`` in rad, rad/s, rad/s^2) and, when the constructor names them, paper 000
Table I's ``thresholds`` and ``saturations`` (us, by channel ``biceps`` / ``triceps``) and the EMD
``tau`` (s); the sensors ``elbow_angle`` (rad, a 1024-count encoder) and ``elbow_velocity``
(rad/s, filtered); the outputs ``biceps`` and ``triceps`` in pulse width (us, 20-500); the
metrics read the signals ``error`` (rad) and the normalised inputs ``u_biceps``, ``u_triceps``
(0-1, the pulse width above threshold over the threshold-to-saturation span).
"""

from fesmj import Controller

CHANNELS = ("biceps", "triceps")


class ArmPD(Controller):
    """u = kp e + kd e' (e = q_d - q, rad); triceps = threshold + max(u, 0) (saturation -
    threshold), biceps the same with max(-u, 0), both at most the saturation (us)."""

    name, outputs, units = "arm-pd", CHANNELS, "us"
    signal_names = ("error", "u_biceps", "u_triceps")

    def __init__(self, reference, kp=2.0, kd=0.1, thresholds=None, saturations=None):
        self.reference, self.kp, self.kd = reference, kp, kd
        self.thresholds = dict(thresholds or {"biceps": 160.0, "triceps": 170.0})
        self.saturations = dict(saturations or {"biceps": 420.0, "triceps": 450.0})

    def bind(self, rig, period):
        self.iq = rig.sensor_index("elbow_angle")
        self.iv = rig.sensor_index("elbow_velocity")
        super().bind(rig, period)

    def law(self, t, readings):
        q_d, qd_d, _ = self.reference(t)
        error = q_d - readings[self.iq]
        u = self.kp * error + self.kd * (qd_d - readings[self.iv])
        drive = {"triceps": min(max(u, 0.0), 1.0), "biceps": min(max(-u, 0.0), 1.0)}
        self.signals = [error, drive["biceps"], drive["triceps"]]
        return [
            self.thresholds[m] + drive[m] * (self.saturations[m] - self.thresholds[m])
            if drive[m] > 0.0
            else 0.0
            for m in CHANNELS
        ]
