"""Runnable replays of the papers' protocols (installed as ``fesmj.scenarios``), one subpackage per
rig or paper: :mod:`.leg` (papers 002 and 001), :mod:`.arm` (000), :mod:`.tricycle` (003) and
:mod:`.asynchronous` (004). Each protocol module defines ``SCENARIO`` (a plan of trials and a
report); ``fesmj run NAME`` (or ``python -m fesmj run NAME``) runs it. The names are entry points
of the ``fesmj.scenario`` group in ``pyproject.toml`` (:func:`fesmj.experiment.registry.table`
``("scenario")`` gives them all)."""
