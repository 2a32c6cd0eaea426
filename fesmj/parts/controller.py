"""Controllers: the contract every controller meets, and the stack that runs several of them.

A :class:`Controller` is called every control period, from the step loop, after the sensors are
sampled for the current state (``mj_step1``) and before the actuation is applied (``mj_step2``).
A :class:`ControlStack` holds several named controllers, each with its own outputs, control period
and signal namespace (``controller/<name>/<signal>`` in records and plots).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import mujoco
import numpy as np

from fesmj.errors import ControllerOutputError, ParameterError, whole_multiple
from fesmj.kernel import Kernel, Stateful, provides_kernel
from fesmj.parts.schedules import play, play_layout

if TYPE_CHECKING:
    from typing import Protocol

    from fesmj.parts.trajectories import Trajectory
    from fesmj.rig.rig import Rig

    class _FollowsAngle(Protocol):
        """A controller that follows the joint angle measured by ``angle_sensor``."""

        angle_sensor: str


class Controller(Stateful):
    """Base class of fesmj controllers (a template method, as scipy's ``OdeSolver.step``).

    The step loop calls the public :meth:`compute`, which calls the subclass's :meth:`law` and
    checks what it returns: one real, finite value per output. A wrong count, a value that is not a
    number, or a non-finite one raises :class:`~fesmj.errors.ControllerOutputError` naming the
    controller, the output and the simulated time. Contract for a subclass:

    * ``outputs``: names of what it drives, in the order :meth:`law` returns values: stimulation
      channels (in the stimulator's ``units``, checked when the simulation is built; the
      stimulator latches them at its pulse times and applies its limits), inputs of the
      simulation's stimulation pattern, or motor actuators of the model (written to their ``ctrl``
      every control period, e.g. a current in A within the actuator's ``ctrlrange``).
    * ``signal_names``: internal signals recorded every step as ``controller/<name>/<signal>``;
      keep ``self.signals`` a list of that many floats, updated by :meth:`law`. ``plot_groups``
      optionally puts signals into a named Rerun plot; ``signal_units`` gives their SI units
      (``"rad"``, ``"rad/s"``: the view and the figures show those in degrees).
    * ``control_period`` (s): how often it runs; None means the simulation's ``control_period``.
      It must be a whole number of physics steps.
    * :meth:`bind` is called once when the simulation is built: resolve sensors with
      ``rig.sensor_index(name)``, read ``period``; then :meth:`reset` is called.
    * :meth:`advisories` (optional) returns warnings about a run from ``t0`` to ``t1`` that is legal
      but suspicious (a reference outside the joint's range); the simulation logs and records them.
    * :meth:`reset` restores the initial state; ``get_state`` / ``set_state`` must capture
      everything :meth:`law` changes, so a saved trial resumes bit for bit (plain attributes do, see
      :class:`~fesmj.kernel.Stateful`).

    ``name`` is the controller's name in its stack (set by the stack; the class attribute is the
    default, the registry name of the built-in controllers).
    """

    name: str = "controller"
    outputs: tuple[str, ...] = ()
    signal_names: tuple[str, ...] = ()
    plot_groups: dict[str, str] = {}
    signal_units: dict[str, str] = {}
    units: str = ""
    control_period: float | None = None
    signals: list[float]

    def bind(self, rig: Rig, period: float) -> None:
        self.dt = period
        self.reset()

    def reset(self) -> None:
        self.signals = [0.0] * len(self.signal_names)

    def advisories(self, rig: Rig, t0: float, t1: float) -> list[str]:
        """Warnings about running from ``t0`` to ``t1`` s (none by default)."""
        return []

    def law(self, t: float, readings: Sequence[float]) -> Sequence[float]:
        """The control law: one command per output for time ``t`` given the sensor ``readings``
        (indexed as ``rig.sensor_index`` says)."""
        raise NotImplementedError(f"{type(self).__name__} must implement law(t, readings)")

    def compute(self, t: float, readings: Sequence[float]) -> Sequence[float]:
        """:meth:`law`, checked (see the class docstring)."""
        out = self.law(t, readings)
        try:
            if len(out) == len(self.outputs) and len(self.signals) == len(self.signal_names):
                for v in out:
                    if v - v != 0.0:
                        break
                else:
                    return out
        except TypeError:
            pass
        raise self._output_error(t, out)

    def _output_error(self, t: float, out: Any) -> ControllerOutputError:
        where = f"controller '{self.name}' ({type(self).__name__}) at t = {t:.4f} s"
        n = len(self.outputs)
        if isinstance(out, (str, bytes)) or not hasattr(out, "__len__"):
            return ControllerOutputError(
                f"{where} returned {out!r}; expected a sequence of {n} numbers, one per "
                f"output {list(self.outputs)}",
                self.name,
                None,
                t,
            )
        if len(out) != n:
            return ControllerOutputError(
                f"{where} returned {len(out)} values for its {n} outputs "
                f"{list(self.outputs)}: {list(out)!r}",
                self.name,
                None,
                t,
            )
        for name, v in zip(self.outputs, out, strict=True):
            try:
                if v - v == 0.0:
                    continue
            except TypeError:
                pass
            return ControllerOutputError(
                f"{where}: output '{name}' is {v!r}, not a finite real number", self.name, name, t
            )
        return ControllerOutputError(
            f"{where}: self.signals has {len(self.signals)} values for the "
            f"{len(self.signal_names)} signal_names {list(self.signal_names)}",
            self.name,
            None,
            t,
        )


class KernelController(Kernel, Controller):
    """A built-in controller: parameters ``p`` and state ``s`` as flat float lists and a kernel

        kernel(p, s, t, reference, readings, out, signals)

    that writes the commands into ``out`` and the recorded signals into ``signals`` (both lists of
    fixed length) and advances ``s`` (:mod:`fesmj.kernel`). ``reference`` is ``(q_d, q_d', q_d'')``
    at ``t`` (or ``None`` for controllers without one). Subclasses set ``kernel``, fill ``p`` in
    :meth:`bind` and ``s`` in :meth:`reset`.
    """

    kernel: Callable[..., None]

    def reset(self) -> None:
        super().reset()
        self._out = [0.0] * len(self.outputs)
        # None: a subclass whose own law() replaces the kernel (or that has none) runs by its law
        self._kernel: Callable[..., None] | None = (
            type(self).kernel if controller_has_kernel(self) else None
        )

    def reference_at(self, t: float):
        return None

    def law(self, t: float, readings: Sequence[float]) -> list[float]:
        kernel = self._kernel
        if kernel is None:  # neither a kernel nor a law of its own: NotImplementedError
            return list(Controller.law(self, t, readings))
        kernel(self.p, self.s, t, self.reference_at(t), readings, self._out, self.signals)
        return self._out

    def compute(self, t: float, readings: Sequence[float]) -> Sequence[float]:
        """:meth:`law` with its check inlined (a kernel always writes one value per output and per
        signal, so only finiteness is left to check): the step loop's hottest call. A subclass
        without a kernel of its own (its own ``law``) gets :meth:`Controller.compute`."""
        kernel = self._kernel
        if kernel is None:
            return Controller.compute(self, t, readings)
        out = self._out
        kernel(self.p, self.s, t, self.reference_at(t), readings, out, self.signals)
        for v in out:
            if not v - v == 0.0:
                raise self._output_error(t, out)
        return out

    def get_state(self):
        """The kernel's state ``s``; a subclass running by its own ``law`` keeps its state in
        attributes (:class:`~fesmj.kernel.Stateful`)."""
        if controller_has_kernel(self):
            return Kernel.get_state(self)
        return Stateful.get_state(self)

    def set_state(self, state) -> None:
        if controller_has_kernel(self):
            Kernel.set_state(self, state)
        else:
            Stateful.set_state(self, state)


def controller_has_kernel(c: Controller) -> bool:
    """Whether controller ``c`` runs by its kernel, in both loops: a :class:`KernelController`
    whose class gives ``kernel`` at least as specifically as ``law``
    (:func:`fesmj.kernel.provides_kernel`) and keeps :meth:`KernelController.compute`. A subclass
    that writes its own ``law`` (a plain-Python :class:`JointTracker`) runs in the Python loop."""
    return (
        isinstance(c, KernelController)
        and provides_kernel(c, "law")
        and type(c).compute is KernelController.compute
    )


def bind_reference(c: Controller, period: float) -> None:
    """Put ``c.reference`` on the control grid of ``period`` s and make its bound call
    ``c.reference_at`` (a list lookup per control step; what the compiled loop reads from the
    trajectory's grid). A :class:`~fesmj.errors.ParameterError` if it is no fesmj trajectory."""
    reference: Any = getattr(c, "reference", None)
    if not all(callable(getattr(reference, k, None)) for k in ("on_grid", "evaluate")):
        raise ParameterError(
            f"{type(c).__name__} '{c.name}'.reference",
            reference if reference is None else type(reference).__name__,
            "a fesmj trajectory (fesmj.parts.trajectories: Sinusoid, Steps, ...)",
        )
    reference.on_grid(period)
    # the bound call shadows the method on purpose (a list lookup per control step)
    c.reference_at = reference.__call__  # type: ignore[attr-defined]


class JointTracker(KernelController):
    """Base of controllers that make one joint follow a
    :class:`~fesmj.parts.trajectories.Trajectory`.

    A subclass sets ``self.reference``, ``self.angle_sensor`` and ``self.velocity_sensor`` in its
    constructor; :meth:`bind` resolves the sensors to ``self.iq`` and ``self.iv``, puts the
    reference on the control grid and keeps its bound call as ``reference_at`` (a list lookup per
    control step). Its signals ``q_d`` and ``error`` are angles (rad), ``error_rate`` and ``e2``
    (the filtered error e1' + alpha e1) angular rates (rad/s).

    A subclass without a kernel writes ``law(t, readings)`` (``self.reference_at(t)`` gives
    ``(q_d, q_d', q_d'')``, ``readings[self.iq]`` the angle) and keeps its state in attributes; it
    runs in the Python loop. :class:`fesmj.LawController` is the compiled route.
    """

    _handles = ("reference_at",)  # the reference's bound call, set by bind (not state)

    signal_units = {"q_d": "rad", "error": "rad", "error_rate": "rad/s", "e2": "rad/s"}
    reference: Trajectory
    angle_sensor: str
    velocity_sensor: str

    def bind(self, rig: Rig, period: float) -> None:
        self.iq, self.iv = (
            rig.sensor_index(self.angle_sensor),
            rig.sensor_index(self.velocity_sensor),
        )
        bind_reference(self, period)
        super().bind(rig, period)

    def advisories(self, rig: Rig, t0: float, t1: float) -> list[str]:
        """A warning when the reference leaves the range of the joint the angle sensor measures
        (sampled every 10 ms, at most 20 000 points): the limb cannot follow it there."""
        m = rig.model
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, rig.sensor_names[self.iq])
        if i < 0 or int(m.sensor_type[i]) != int(mujoco.mjtSensor.mjSENS_JOINTPOS):
            return []
        j = int(m.sensor_objid[i])
        if not m.jnt_limited[j]:
            return []
        low, high = (float(v) for v in m.jnt_range[j])
        q = self.reference.evaluate(
            np.linspace(t0, t1, int(min(20000, max(2, (t1 - t0) / 0.01 + 1))))
        )[0]
        q_min, q_max = float(np.min(q)), float(np.max(q))
        if q_min >= low - 1e-9 and q_max <= high + 1e-9:
            return []
        return [
            f"controller '{self.name}': the reference spans {math.degrees(q_min):.1f} to "
            f"{math.degrees(q_max):.1f} deg, beyond the range of joint '{m.joint(j).name}' "
            f"({math.degrees(low):.1f} to {math.degrees(high):.1f} deg): the limb cannot "
            "follow it there"
        ]


class OpenLoop(Controller):
    """Plays a fixed command per output: ``commands[output](t)`` (stimulator units, or motor units).

    Each command is a function of time: a :mod:`fesmj.parts.schedules` schedule (data a trial spec
    can carry) or any callable. Useful for identification protocols and tests (recruitment ramps,
    step trains, random input). Stateless.
    """

    name = "open-loop"

    def __new__(cls, commands: Mapping[str, Callable[[float], float]] | None = None, units=""):
        """A :class:`ScheduledOpenLoop` (which runs compiled) when every command is a built-in
        schedule. (``commands`` may be missing: copying and unpickling call ``__new__`` alone.)"""
        if (
            cls is OpenLoop
            and isinstance(commands, Mapping)
            and commands
            and play_layout(list(commands.values())) is not None
        ):
            return super().__new__(ScheduledOpenLoop)
        return super().__new__(cls)

    def __init__(self, commands: Mapping[str, Callable[[float], float]], units: str = ""):
        if not commands:
            raise ParameterError("commands", commands, "one command function per output")
        self.outputs = tuple(commands)
        self._functions = [commands[o] for o in self.outputs]
        for o, f in zip(self.outputs, self._functions, strict=True):
            if not callable(f):
                raise ParameterError(f"commands['{o}']", f, "a function of time t (s)")
        self.units = units
        self.signal_names = ()

    def law(self, t: float, readings: Sequence[float]) -> list[float]:
        return [f(t) for f in self._functions]

    def get_state(self):
        return None


class ScheduledOpenLoop(KernelController, OpenLoop):
    """:class:`OpenLoop` whose every command is a built-in schedule
    (:data:`fesmj.parts.schedules.KINDS`): its kernel :func:`fesmj.parts.schedules.play` plays
    them, so it runs in the compiled loop too (the same commands, bit for bit, in both loops).
    ``OpenLoop(commands)`` gives one whenever it can. Stateless."""

    kernel = staticmethod(play)

    def __init__(self, commands: Mapping[str, Callable[[float], float]], units: str = ""):
        OpenLoop.__init__(self, commands, units)
        layout = play_layout(self._functions)
        if layout is None:
            raise ParameterError("commands", commands, "built-in schedules only (OpenLoop: any)")
        self.p, self.s = layout, []


# ---------------------------------------------------------------- the stack


class ControlStack:
    """Named controllers run by one simulation.

    ``controllers``: a controller, a sequence of them (named by their ``name``) or a mapping
    ``name -> controller``. Names must be unique; so must outputs across the stack (two controllers
    cannot drive one output). :meth:`bind` checks each controller's outputs against what the
    simulation can drive, its units against the stimulator's and its period against the physics
    step, then binds it.
    """

    def __init__(
        self, controllers: Controller | Sequence[Controller] | Mapping[str, Controller] | None
    ):
        if controllers is None:
            entries: list[tuple[str, Controller]] = []
        elif isinstance(controllers, Controller):
            entries = [(controllers.name, controllers)]
        elif isinstance(controllers, Mapping):
            entries = [(str(k), v) for k, v in controllers.items()]
        elif isinstance(controllers, Iterable) and not isinstance(controllers, (str, bytes)):
            entries = [(getattr(c, "name", str(i)), c) for i, c in enumerate(controllers)]
        else:
            raise ParameterError(
                "controllers",
                controllers,
                "None, a fesmj.Controller, a sequence of them or a mapping name -> controller",
            )
        for name, c in entries:
            if not isinstance(c, Controller):
                raise ParameterError(
                    f"controllers['{name}']", type(c).__name__, "a fesmj.Controller"
                )
        names = [n for n, _ in entries]
        if len(set(names)) != len(names) or any(not n or "/" in n for n in names):
            raise ParameterError("controller names", names, "distinct non-empty names without '/'")
        self.entries = entries
        self.names = names
        self.controllers = [c for _, c in entries]

    def __len__(self) -> int:
        return len(self.entries)

    def bind(
        self, rig: Rig, timestep: float, default_period: float, units: str, drivable: Sequence[str]
    ) -> None:
        """Validate and bind every controller; sets ``every`` (physics steps per control period, per
        controller) and ``sample_every`` (their greatest common divisor: how often sensors are
        read)."""
        owner: dict[str, str] = {}
        self.every = []
        for name, c in self.entries:
            c.name = name
            label = f"{type(c).__name__} '{name}'"
            if c.units and c.units != units:
                raise ParameterError(
                    f"{label}.units",
                    c.units,
                    f"the stimulator's units '{units}' (gains are per stimulator unit)",
                )
            missing = [o for o in c.outputs if o not in drivable]
            if missing:
                raise ParameterError(
                    f"{label}.outputs",
                    missing,
                    f"outputs the simulation can drive: {list(drivable)}",
                )
            for o in c.outputs:
                if o in owner:
                    raise ParameterError(
                        f"{label}.outputs",
                        o,
                        f"an output no other controller drives "
                        f"(controller '{owner[o]}' drives '{o}')",
                    )
                owner[o] = name
            period = default_period if c.control_period is None else c.control_period
            self.every.append(
                whole_multiple(f"{label}.control_period", period, timestep, "physics timestep")
            )
            c.bind(rig, self.every[-1] * timestep)
        self.sample_every = math.gcd(*self.every) if self.every else 1

    def reset(self) -> None:
        for c in self.controllers:
            c.reset()

    def advisories(self, rig: Rig, t0: float, steps: int, timestep: float) -> list[str]:
        """Warnings about running ``steps`` physics steps from ``t0``: a run shorter than a control
        period, and each controller's own (:meth:`Controller.advisories`)."""
        longest = max(self.every, default=1) * timestep
        out = (
            [
                f"duration {steps * timestep:g} s is shorter than a control period "
                f"({longest:g} s): the controllers run once at most"
            ]
            if steps * timestep < longest - 1e-12
            else []
        )
        return out + [
            m for c in self.controllers for m in c.advisories(rig, t0, t0 + steps * timestep)
        ]

    def column_names(self) -> list[str]:
        return [f"controller/{n}/{s}" for n, c in self.entries for s in c.signal_names]

    def plot_groups(self) -> dict[str, str]:
        """Record column -> plot group (:mod:`fesmj.view.plot_groups`):
        ``controller/<name>/<signal>`` from each controller's ``plot_groups``; a joint tracker's q_d
        in ``tracking`` (unless it says otherwise) with the sensor of the angle it follows."""
        out = {}
        for n, c in self.entries:
            groups = {
                **({"q_d": "tracking"} if isinstance(c, JointTracker) else {}),
                **(c.plot_groups or {}),
            }
            out.update({f"controller/{n}/{s}": g for s, g in groups.items() if s in c.signal_names})
            if groups.get("q_d") == "tracking" and "q_d" in c.signal_names:
                # a controller plotting its q_d as tracking follows an angle sensor
                out[f"sensor/{cast('_FollowsAngle', c).angle_sensor}"] = "tracking"
        return out
