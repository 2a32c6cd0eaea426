"""A controller written as a plain control law with named inputs: fesmj lays out its parameters,
state and sensor indices and generates its kernel, so it runs in the compiled loop as fesmj's own
controllers do (and, unchanged, in the Python loop, with the same record bit for bit).

    @fesmj.control_law(sensors=("knee_angle",), signals=("error",))
    def bang_bang(t, q_d, knee_angle, on=70.0):
        error = q_d - knee_angle
        return (on if error > 0.0 else 0.0), error

    class BangBang(fesmj.LawController):
        name, outputs, units, kernel = "bang-bang", ("quadriceps",), "mA", bang_bang

    controller = BangBang(reference, on=60.0)

The law's arguments are matched by name (any order):

* ``t``: the time (s); ``dt``: the control period (s);
* ``q_d``, ``q_d_dot``, ``q_d_ddot``: the reference at ``t`` (rad, rad/s, rad/s^2; the controller
  is then built with a ``reference`` trajectory of :mod:`fesmj.parts.trajectories`);
* each name in ``sensors``: that sensor's reading after its measurement model (the rig's sensor of
  that name, or the one the controller's ``sensors={"name": "rig_sensor"}`` maps it to; a vector
  sensor's component is ``"power_meter_left/z"``);
* each name in ``state``: its value at this control step;
* every other argument: a parameter, a keyword of the controller (default: the law's default).

It returns its ``outputs`` commands, then its ``signals``, then the new value of each ``state``, in
the declared orders: one float, or a tuple of floats. Its body must compile with ``numba.njit``
(float arithmetic, ``math``, ``if``, loops, calls of plain functions that do the same): the kernel
contract of :mod:`fesmj.kernel`. The decorator returns the generated kernel
``kernel(p, s, t, ref, readings, out, signals)`` (:class:`~fesmj.parts.controller.KernelController`)
with the description as ``.law_layout`` and the plain law as ``.law``; the kernel lives in this
module under a name hashed from the law, so the compiled block imports it wherever the law was
defined (a script, a notebook, a function).
"""

from __future__ import annotations

import hashlib
import inspect
import linecache
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

from fesmj.errors import ParameterError, finite
from fesmj.parts.controller import KernelController, bind_reference

REFERENCE = ("q_d", "q_d_dot", "q_d_ddot")
#: keywords of a LawController that are not the law's parameters
RESERVED = ("reference", "sensors", "outputs", "name", "units", "p", "s", "ref", "out", "y")


@dataclass(frozen=True)
class LawLayout:
    """What a control law reads and writes: its argument names in order; its parameters (with
    defaults, None for none), state (with initial values), sensors, signals and how many outputs;
    ``p`` = parameters, then ``dt`` if read, then one sensor index per sensor; ``s`` = state."""

    arguments: tuple[str, ...]
    params: tuple[str, ...]
    defaults: tuple[float | None, ...]
    state: tuple[str, ...]
    initial: tuple[float, ...]
    sensors: tuple[str, ...]
    signals: tuple[str, ...]
    outputs: int

    @property
    def reads_reference(self) -> bool:
        return any(a in REFERENCE for a in self.arguments)

    @property
    def reads_dt(self) -> bool:
        return "dt" in self.arguments

    def pack(self, values: Mapping[str, float], dt: float, indices: Sequence[int]) -> list[float]:
        """The kernel's ``p``: parameter values, ``dt`` if the law reads it, sensor indices."""
        return (
            [float(values[n]) for n in self.params]
            + ([float(dt)] if self.reads_dt else [])
            + [float(i) for i in indices]
        )


def _expression(layout: LawLayout, name: str) -> str:
    """The kernel's source expression of the law's argument ``name``."""
    n_p = len(layout.params)
    if name == "t":
        return "t"
    if name in REFERENCE:
        return f"ref[{REFERENCE.index(name)}]"
    if name == "dt":
        return f"p[{n_p}]"
    if name in layout.sensors:
        return f"y[int(p[{n_p + layout.reads_dt + layout.sensors.index(name)}])]"
    if name in layout.state:
        return f"s[{layout.state.index(name)}]"
    return f"p[{layout.params.index(name)}]"


def kernel_source(layout: LawLayout, name: str) -> str:
    """The source of the kernel that calls the law ``_law`` on its named inputs and writes its
    outputs, signals and new state (module docstring)."""
    call = ", ".join(_expression(layout, a) for a in layout.arguments)
    targets = (
        [f"out[{i}]" for i in range(layout.outputs)]
        + [f"sig[{i}]" for i in range(len(layout.signals))]
        + [f"s[{i}]" for i in range(len(layout.state))]
    )
    lines = [f"def {name}(p, s, t, ref, y, out, sig):", f"    r = _law({call})"]
    if len(targets) == 1:
        lines.append(f"    {targets[0]} = r")
    else:
        lines += [f"    {target} = r[{i}]" for i, target in enumerate(targets)]
    return "\n".join(lines) + "\n"


def _names(kind: str, names: Sequence[str] | Mapping[str, float]) -> tuple[str, ...]:
    if isinstance(names, str) or not all(isinstance(n, str) and n.isidentifier() for n in names):
        raise ParameterError(kind, names, "a tuple of names that are Python identifiers")
    return tuple(names)


def _law_digest(fn: Callable[..., Any]) -> str:
    """A hash of the law's source (its byte code where the source cannot be read)."""
    try:
        text = inspect.getsource(fn)
    except (OSError, TypeError):
        text = repr((fn.__code__.co_code, fn.__code__.co_consts, fn.__code__.co_names))
    return hashlib.sha256(f"{fn.__module__}.{fn.__qualname__}\n{text}".encode()).hexdigest()


def control_law(
    *,
    sensors: Sequence[str] = (),
    signals: Sequence[str] = (),
    state: Sequence[str] | Mapping[str, float] = (),
    outputs: int = 1,
):
    """Decorator: the kernel of a control law with named inputs (module docstring).

    ``sensors``: the names of the readings it takes; ``signals``: what it records
    (``controller/<name>/<signal>``); ``state``: names of its state (initial values 0.0, or a
    mapping name -> initial value); ``outputs``: how many commands it returns first (the
    controller's ``outputs`` name them)."""
    layout_of = {
        "sensors": _names("sensors", sensors),
        "signals": _names("signals", signals),
        "state": _names("state", state),
    }
    named = [*layout_of["sensors"], *layout_of["state"]]
    if len(set(named)) != len(named) or set(named) & {"t", "dt", *REFERENCE}:
        raise ParameterError(
            "sensors and state", named, f"distinct names, none of {['t', 'dt', *REFERENCE]}"
        )
    if isinstance(outputs, bool) or not isinstance(outputs, int) or outputs < 1:
        raise ParameterError("outputs", outputs, "a whole number of commands >= 1")
    initial = tuple(
        finite(f"state['{n}']", float(state[n])) if isinstance(state, Mapping) else 0.0
        for n in layout_of["state"]
    )

    def decorate(fn: Callable[..., Any]) -> Callable[..., None]:
        where = f"control law {fn.__qualname__}"
        signature = inspect.signature(fn)
        arguments = tuple(signature.parameters)
        bad = [
            a
            for a, p in signature.parameters.items()
            if p.kind not in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) or a in RESERVED
        ]
        if bad:
            raise ParameterError(
                f"{where} arguments",
                bad,
                f"plain named arguments, none of {list(RESERVED)} (fesmj.control_law)",
            )
        special = ("t", "dt", *REFERENCE, *layout_of["sensors"], *layout_of["state"])
        params = tuple(a for a in arguments if a not in special)
        defaults = tuple(
            None
            if signature.parameters[a].default is inspect.Parameter.empty
            else finite(f"{where} default of {a}", signature.parameters[a].default)
            for a in params
        )
        layout = LawLayout(
            arguments,
            params,
            defaults,
            layout_of["state"],
            initial,
            layout_of["sensors"],
            layout_of["signals"],
            outputs,
        )
        # a name from the law and its layout: the same in every process (the block's source)
        digest = hashlib.sha256(f"{_law_digest(fn)}{layout!r}".encode()).hexdigest()[:16]
        name = f"law_{fn.__name__}_{digest}"
        source = kernel_source(layout, name)
        filename = f"<fesmj control law {name}>"
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
        namespace: dict[str, Any] = {"_law": fn, "__name__": __name__}
        exec(compile(source, filename, "exec"), namespace)
        kernel = namespace[name]
        kernel.__module__, kernel.__doc__ = __name__, fn.__doc__
        kernel.law, kernel.law_layout = fn, layout
        setattr(sys.modules[__name__], name, kernel)  # importable: the compiled block imports it
        return kernel

    return decorate


class LawController(KernelController):
    """A controller whose ``kernel`` is a :func:`control_law`. A subclass sets ``kernel`` (the
    decorated law), ``name``, ``outputs`` (the channels, pattern inputs or motors its commands
    drive, in order) and ``units``; it is built as ``Cls(reference, sensors=..., **params)``:

    * ``reference``: a trajectory (:mod:`fesmj.parts.trajectories`), required when the law reads
      ``q_d`` / ``q_d_dot`` / ``q_d_ddot``, else None;
    * ``sensors``: law sensor name -> the rig's sensor (default: the same name);
    * ``outputs``, ``name``: override the class's (e.g. one controller per side);
    * every parameter of the law as a keyword (default: the law's default).

    The state starts at the law's initial values at every reset; signals start at 0.
    """

    kernel: Callable[..., None]

    def __init__(
        self,
        reference=None,
        *,
        sensors: Mapping[str, str] | None = None,
        outputs: Sequence[str] | None = None,
        name: str | None = None,
        **params: float,
    ):
        layout = self.law_layout()
        label = f"{type(self).__name__}"
        unknown = [k for k in params if k not in layout.params]
        if unknown:
            raise ParameterError(
                f"{label} keywords", unknown, f"the law's parameters {layout.params}"
            )
        values = {}
        for n, default in zip(layout.params, layout.defaults, strict=True):
            if n not in params and default is None:
                raise ParameterError(f"{label}.{n}", "missing", "a finite number (no default)")
            values[n] = finite(f"{label}.{n}", params[n] if n in params else cast(float, default))
        if layout.reads_reference and reference is None:
            raise ParameterError(
                f"{label}.reference",
                None,
                "a trajectory: the law reads q_d (fesmj.parts.trajectories)",
            )
        sensors = dict(sensors or {})
        if any(k not in layout.sensors for k in sensors):
            raise ParameterError(f"{label}.sensors", sensors, f"keys among {layout.sensors}")
        self.sensor_map = {n: sensors.get(n, n) for n in layout.sensors}
        self.reference, self.values = reference, values
        if outputs is not None:
            self.outputs = tuple(outputs)
        if name is not None:
            self.name = name
        self.signal_names = layout.signals
        self.p, self.s = [], list(layout.initial)

    @classmethod
    def law_layout(cls) -> LawLayout:
        layout = getattr(getattr(cls, "kernel", None), "law_layout", None)
        if not isinstance(layout, LawLayout):
            raise ParameterError(
                f"{cls.__name__}.kernel",
                getattr(cls, "kernel", None),
                "a control law decorated with fesmj.control_law",
            )
        return layout

    def bind(self, rig, period: float) -> None:
        layout = self.law_layout()
        if len(self.outputs) != layout.outputs:
            raise ParameterError(
                f"{type(self).__name__} '{self.name}'.outputs",
                list(self.outputs),
                f"{layout.outputs} names: the law returns {layout.outputs} command(s) first",
            )
        if self.reference is not None:
            bind_reference(self, period)
        indices = [rig.sensor_index(self.sensor_map[n]) for n in layout.sensors]
        self.p = layout.pack(self.values, period, indices)
        super().bind(rig, period)

    def reset(self) -> None:
        super().reset()
        self.s[:] = self.law_layout().initial


__all__ = ["LawController", "LawLayout", "control_law"]
