"""The parts layer: everything the step loop advances. Muscles as motor-unit pools and their
stages (:mod:`.muscle`), the stimulator, the stimulation pattern stage, measurement models,
trajectories, command schedules, protocol events and the controller bases with the control stack.
Imports the rig layer and the base modules only."""
