"""Paper 004: multi-channel asynchronous against conventional stimulation on the leg extension
machine (isometric fatigue, force ripple, recruitment, RISE and switched sliding-mode tracking),
its sequential stimulation pattern, the virtual legs of its cohorts and their gain tuning."""
