"""The experiment layer: trials as data (:class:`~fesmj.experiment.trial.TrialSpec`,
:func:`~fesmj.experiment.trial.run_trial`), the registry of named components, generic metrics,
scenarios as plans of trials with their reports, executors (serial, processes, Ray), sweeps and the
runner that saves each trial. Imports the view, the engine and below; never a scenario or a
controller module (those reach it through the registry)."""
