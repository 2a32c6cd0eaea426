"""Controllers from the papers (installed as ``fesmj.controllers``). Each runs inside the
simulation's step loop (see :class:`fesmj.parts.controller.Controller` for the contract). Their
names (``pd``, ``rise``, ...) are entry points of the ``fesmj.controller`` group in
``pyproject.toml``, resolved by :mod:`fesmj.experiment.registry` on first use."""

from fesmj.controllers.adaptive_admittance import AdaptiveAdmittance
from fesmj.controllers.async_rise import AsyncRISE
from fesmj.controllers.cadence import Cadence, CadenceRamp
from fesmj.controllers.fatigue_compensation import FatigueCompensation
from fesmj.controllers.pd import PD
from fesmj.controllers.pd_a import PDA
from fesmj.controllers.pd_dc import PDDC
from fesmj.controllers.pd_nn import PDNN
from fesmj.controllers.rider import Rider
from fesmj.controllers.rise import RISE
from fesmj.controllers.switched import Switched

__all__ = [
    "PD",
    "RISE",
    "FatigueCompensation",
    "PDNN",
    "PDDC",
    "PDA",
    "Cadence",
    "CadenceRamp",
    "AdaptiveAdmittance",
    "Rider",
    "AsyncRISE",
    "Switched",
]
