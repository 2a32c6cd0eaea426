"""The leg extension machine: paper 002 (RISE tracking, trajectories, the step with a load change)
and paper 001 (isometric identification, fatigue-compensation tracking) protocols."""
