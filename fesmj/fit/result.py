"""What a calibration fits (:class:`FitParameter`) and what it gives (:class:`CalibrationResult`,
the content of ``calibration.json``); :mod:`fesmj.fit.calibrate` fits, :mod:`fesmj.fit.files`
writes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fesmj.errors import ParameterError
from fesmj.fit.problems import finite_number, parse_number


@dataclass(frozen=True)
class FitParameter:
    """One fitted value: ``address`` (``participant.<dotted path>``), ``lower < upper`` (its units),
    ``start`` (None: the participant's value)."""

    address: str
    lower: float
    upper: float
    start: float | None = None

    def __post_init__(self) -> None:
        head, _, path = self.address.partition(".")
        if head != "participant" or not path:
            raise ParameterError(
                "--fit",
                self.address,
                "participant.<dotted path> (a value of the participant file, "
                "e.g. participant.muscles.biceps.emd)",
            )
        lo, hi = (
            finite_number(f"--fit {self.address} lower bound", self.lower),
            finite_number(f"--fit {self.address} upper bound", self.upper),
        )
        if not lo < hi:
            raise ParameterError(
                f"--fit {self.address}", f"{lo:g}:{hi:g}", "LOWER:UPPER with lower < upper"
            )
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        if self.start is not None:
            object.__setattr__(
                self, "start", finite_number(f"--fit {self.address} start", self.start)
            )

    @property
    def path(self) -> str:
        """The dotted path inside the participant file."""
        return self.address.partition(".")[2]

    @classmethod
    def parse(cls, text: str) -> FitParameter:
        """``"participant.muscles.biceps.emd=0.05:0.15"`` (optionally ``@START``)."""
        address, sep, rest = str(text).partition("=")
        bounds, _, start = rest.partition("@")
        lo, colon, hi = bounds.partition(":")
        if not sep or not address or not colon:
            raise ParameterError(
                "--fit",
                text,
                "ADDRESS=LOWER:UPPER[@START], e.g. participant.muscles.biceps.emd=0.05:0.15",
            )
        return cls(
            address.strip(),
            parse_number("--fit " + address, lo),
            parse_number("--fit " + address, hi),
            parse_number("--fit " + address, start) if start else None,
        )


@dataclass
class CalibrationResult:
    """What a fit gives (see :func:`calibrate`); ``to_dict`` is the content of
    ``calibration.json``."""

    parameters: list[FitParameter]
    start: list[float]
    values: list[float]
    se: list[float | None]
    covariance: list[list[float]] | None
    correlation: list[list[float | None]] | None  # None where not finite (e.g. a zero SE)
    uncertainty: str
    cost: float
    start_cost: float
    residuals: list[dict[str, Any]]
    m: int
    evaluations: int
    trials: int
    method: str
    message: str
    success: bool
    bound_hit: list[str]
    command: str = ""
    scenario: str = ""
    participant: str = ""
    rig: str = ""
    warnings: list[str] = field(default_factory=list)
    partial: bool = False  # the best point of an unfinished fit (fesmj.fit.progress)

    def fitted(self) -> dict[str, float]:
        return {p.address: v for p, v in zip(self.parameters, self.values, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "rig": self.rig,
            "participant": self.participant,
            "method": self.method,
            "command": self.command,
            "success": self.success,
            "partial": self.partial,
            "message": self.message,
            "parameters": [
                {
                    "address": p.address,
                    "lower": p.lower,
                    "upper": p.upper,
                    "start": s,
                    "value": v,
                    "se": se,
                    "bound_hit": b,
                }
                for p, s, v, se, b in zip(
                    self.parameters, self.start, self.values, self.se, self.bound_hit, strict=True
                )
            ],
            "values": self.fitted(),
            "cost": self.cost,
            "start_cost": self.start_cost,
            "residuals": self.residuals,
            "m": self.m,
            "n": len(self.parameters),
            "uncertainty": self.uncertainty,
            "covariance": self.covariance,
            "correlation": self.correlation,
            "evaluations": self.evaluations,
            "trials": self.trials,
            "warnings": self.warnings,
        }
