"""The README's example controller ("Adding a controller"): full stimulation of the quadriceps
below the reference, none above it. Evaluate it on the leg extension machine's protocols:

    fesmj evaluate examples/controllers/bang_bang.py:BangBang --rig leg [--param on=60] [--quick]
"""

from fesmj import Controller


class BangBang(Controller):
    """Full stimulation below the reference, none above it (a deliberately crude tracker)."""

    name, outputs, units, signal_names = "bang-bang", ("quadriceps",), "mA", ("error",)

    def __init__(self, reference, on=70.0):
        self.reference, self.on = reference, on

    def bind(self, rig, period):
        self.iq = rig.sensor_index("knee_angle")
        super().bind(rig, period)

    def law(self, t, readings):
        error = self.reference(t)[0] - readings[self.iq]
        self.signals = [error]
        return [self.on if error > 0.0 else 0.0]
