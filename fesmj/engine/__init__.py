"""The engine layer: one :class:`~fesmj.engine.simulation.Simulation` (assembly, public API), its
checkpoints (divergence checks, sinks, snapshots), the step loops that advance it (the Python
reference loop and the compiled loop) and the trial record. Imports the parts, the participant, the
rig and the base modules."""
