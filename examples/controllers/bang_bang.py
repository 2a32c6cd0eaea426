"""The README's example controller ("Adding a controller"): full stimulation of the quadriceps
below the reference, none above it, written as a control law so that it runs in the compiled loop.
Evaluate it on the leg extension machine's protocols:

    fesmj evaluate examples/controllers/bang_bang.py:BangBang --rig leg [--param on=60] [--quick]
"""

import fesmj


@fesmj.control_law(sensors=("knee_angle",), signals=("error",))
def bang_bang(t, q_d, knee_angle, on=70.0):
    """Full stimulation (mA) below the reference, none above it (a deliberately crude tracker)."""
    error = q_d - knee_angle
    return (on if error > 0.0 else 0.0), error


class BangBang(fesmj.LawController):
    name, outputs, units, kernel = "bang-bang", ("quadriceps",), "mA", bang_bang
