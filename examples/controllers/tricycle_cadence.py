"""A minimal cadence controller for the split-crank FES tricycle (paper 003's rig): one per crank,
proportional to the crank's cadence error, on top of a constant base stimulation, from the
switch-on time. The tricycle's stimulation pattern gates its command to the muscles by crank
angle (the crank-angle windows). Evaluate it:

    fesmj evaluate examples/controllers/tricycle_cadence.py:TricycleCadence --rig tricycle \\
        [--param kp=60] [--quick]

What the tricycle's protocol gives and reads: ``reference`` (the crank angle: ``reference(t)``
returns ``(q_d, q_d', q_d'')`` in rad, rad/s, rad/s^2; a ramp to 50 RPM over the first 20 s) and,
when the constructor names them, ``channel`` (the pattern input it drives: ``u_h_left`` or
``u_h_right``, one controller per crank), ``angle_sensor`` and ``velocity_sensor``
(``crank_<side>_angle``, rad; ``crank_<side>_velocity``, rad/s), ``t_on`` (s, when the
stimulation controllers switch on after the motor-only ramp) and ``rho`` (us, the comfort limit of
the rider's channels). The metrics read the rig's signals (``pattern/u_h_<side>``, the crank
velocities, the motors), not the controller's.
"""

from fesmj import Controller


class TricycleCadence(Controller):
    """u_h = min(rho, max(0, u0 + kp (q_d' - q'))) for t >= t_on, else 0 (us; q' in rad/s)."""

    name, units, signal_names = "tricycle-cadence", "us", ("u_h", "cadence_error")

    def __init__(
        self,
        reference,
        kp=60.0,
        u0=150.0,
        channel="u_h_left",
        velocity_sensor="crank_left_velocity",
        t_on=20.0,
        rho=300.0,
    ):
        self.reference, self.kp, self.u0 = reference, kp, u0
        self.outputs = (channel,)
        self.velocity_sensor, self.t_on, self.rho = velocity_sensor, t_on, rho

    def bind(self, rig, period):
        self.iv = rig.sensor_index(self.velocity_sensor)
        super().bind(rig, period)

    def law(self, t, readings):
        error = self.reference(t)[1] - readings[self.iv]
        u = min(self.rho, max(0.0, self.u0 + self.kp * error)) if t >= self.t_on else 0.0
        self.signals = [u, error]
        return [u]
