"""From simulation to the lab: ScienceMode 2 (Hasomed RehaStim 2) packets, a virtual RehaStim
that lets a lab's unchanged pysciencemode script stimulate a virtual participant, a stimulator
backend that drives a real (or the virtual) device through pysciencemode with safety rules, and a
real-time runner for a control stack against a rig. See ``docs/device.md``."""
