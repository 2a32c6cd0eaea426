"""Runnable replays of the papers' protocols (installed as ``fesmj.scenarios``), one subpackage per
rig or paper: :mod:`.leg` (papers 002 and 001), :mod:`.arm` (000), :mod:`.tricycle` (003) and
:mod:`.asynchronous` (004). Each protocol module defines ``SCENARIO`` (a plan of trials and a
report) and runs as ``python -m fesmj.scenarios.<rig>.<module>``; ``fesmj run NAME`` runs it from
the command line. The names are entry points of the ``fesmj.scenario`` group in
``pyproject.toml`` (:func:`fesmj.experiment.registry.table` ``("scenario")`` gives them all)."""
