"""Every rig and the papers' tasks as Gymnasium environments (``gymnasium.make("fesmj/...")``).

**Action**: one value per output the agent drives (:mod:`fesmj.envs.tasks`), normalised so that 1
is the stimulator's allowed maximum on that channel (its comfort limit, or the device's maximum
where no comfort limit is set) and 0 no stimulation: ``command = action * limit`` in the
stimulator's units (mA or us). The command goes to fesmj's
:class:`~fesmj.parts.stimulator.Stimulator` as a controller's would: it latches it at its pulse
times, clips it to the comfort and device limits, rounds it to the device's resolution and
delivers nothing below the device minimum, so an action outside [0, 1] is limited as on the real
device (the action space is [0, 1]). Outputs that are a pattern's inputs (the tricycle's crank
windows, paper 004's asynchronous channels) are scaled by the smallest limit of the channels.
``units=True`` takes actions in the stimulator's units instead (``[0, limit]``). With
``motors=True`` the agent also drives the task's motors (the tricycle's, in place of its adaptive
admittance controller): one value per motor in [-1, 1] of the actuator's control range.

**Observation** (float64): ``[t, readings..., q_d(t + h), q_d'(t + h) for h in (0, *lookahead)]``:
the time (s), every sensor of the rig as a controller reads it (after the trial's measurement
models: encoder counts, velocity estimates; not the muscles' hidden state), and the reference
(rad, rad/s) of the replaced controller now and ``lookahead`` seconds ahead. With
``observe_fatigue=True`` the muscles' hidden fatigue state follows (:mod:`fesmj.envs.hidden`: each
muscle's fitness ``phi``, and each recruitment group's on a pulse-level muscle). The names of the
entries, in order, are :attr:`FesEnv.observation_names` (``"time_s"``, ``"sensor/<sensor>"``,
``"reference/angle@+<h>s"``, ``"reference/velocity@+<h>s"``, ``"muscle/<muscle>/fatigue/phi"``).

**Reward** per agent step: ``-(e / 10 deg)^2 - stimulation_cost * mean((command / limit)^2)``,
with ``e`` the tracking error ``q_d(t) - q(t)`` (rad) of the replaced controller's angle sensor
at the step's end (the knee, the elbow, the left crank) and ``stimulation_cost`` 0.01 by default.

**Episode**: the protocol's duration (``duration`` to shorten it), truncated at its end; a
diverging simulation (:class:`~fesmj.errors.SimulationDivergedError`) terminates it, with the
error's message in ``info["diverged"]``. ``reset(seed=s)`` rebuilds the trial with seed ``s``
(noise, variability and seeded controllers draw from it); the same seed gives the same episode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from fesmj.engine.record import TrialRecord
from fesmj.engine.simulation import Simulation
from fesmj.envs.agent import AgentCommand, sense
from fesmj.envs.hidden import HiddenFatigue
from fesmj.envs.render import Renderer
from fesmj.envs.tasks import AGENT, agent_spec, scenario_spec, task
from fesmj.errors import FesmjError, ParameterError
from fesmj.experiment import registry
from fesmj.experiment.trial import build_simulation

ERROR_SCALE = math.radians(10.0)
#: How far (units in the last place) :meth:`FesEnv.actions` looks for an exact factor.
ULPS = 4


def exact_factor(command: float, limit: float) -> float:
    """The float ``a`` nearest ``command / limit`` with ``a * limit == command`` within
    :data:`ULPS` ulps, else ``command / limit``."""
    a = command / limit
    for direction in (math.inf, -math.inf):
        b = a
        for _ in range(ULPS):
            b = math.nextafter(b, direction)
            if b * limit == command:
                return b
    return a


class FesEnv(gym.Env):
    """A fesmj trial as a Gymnasium environment (module docstring).

    Parameters: ``task_id`` (``"fesmj/LegTracking-v0"``, ...; ``fesmj.envs.TASKS``),
    ``participant`` (of the task's rig; None: the scenario's first), ``duration`` (s; None: the
    protocol's), ``seed``, ``control_period`` (s; None: the replaced controllers'), ``lookahead``
    (s), ``stimulation_cost``, ``render_mode`` (None or ``"rgb_array"``), ``protocol`` (the trial
    name's suffix; None: the task's), ``units`` (actions in the stimulator's units, ``[0, limit]``
    per output, instead of normalised: every command exactly representable), ``motors`` (the agent
    drives the task's motors too, each in [-1, 1] of its actuator's control range, instead of the
    task's motor controller: the tricycle's admittance controller), ``observe_fatigue`` (the
    observation ends with the muscles' hidden fatigue state, :mod:`fesmj.envs.hidden`),
    ``view_signals`` (the agent's stand-in records the replaced controller's reference and error
    and its own commands, ``controller/agent/...``, for the view of ``fesmj run``; 4-8 % of an agent
    step at 1 ms, ``benchmarks/bench_agent_view.py``; off unless :meth:`stream` turns it on)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task_id: str,
        participant: str | None = None,
        duration: float | None = None,
        seed: int = 0,
        control_period: float | None = None,
        lookahead: tuple[float, ...] = (0.1, 0.25),
        stimulation_cost: float = 0.01,
        render_mode: str | None = None,
        protocol: str | None = None,
        units: bool = False,
        motors: bool = False,
        observe_fatigue: bool = False,
        view_signals: bool = False,
    ):
        self.task = task(task_id)
        if render_mode not in (None, "rgb_array"):
            raise ParameterError("render_mode", render_mode, "None or 'rgb_array'")
        self.render_mode = render_mode
        self.lookahead = tuple(float(h) for h in lookahead)
        self.stimulation_cost = float(stimulation_cost)
        self.participant, self.duration, self.protocol = participant, duration, protocol
        self.control_period = control_period
        self.keep = () if motors else self.task.keep
        self.observe_fatigue = bool(observe_fatigue)
        self.view_signals = bool(view_signals)
        self._sim: Simulation = self._build(seed)
        n_obs, n_hidden = len(self.observation_names), len(self.hidden.names) if self.hidden else 0
        low = np.full(n_obs, -np.inf)
        high = np.full(n_obs, np.inf)
        low[n_obs - n_hidden :], high[n_obs - n_hidden :] = 0.0, 1.0  # fitness is in [0, 1]
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        self.units = bool(units)
        high = self.limits if self.units else np.ones(len(self.outputs))
        low = np.where([o in self._sim.motor_names for o in self.outputs], -high, 0.0)
        self.scale = np.ones(len(self.outputs)) if self.units else self.limits
        self._scale: tuple[float, ...] = tuple(self.scale.tolist())  # the per-step math: floats
        self.action_space = gym.spaces.Box(low, high, dtype=np.float64)
        self._renderer: Renderer | None = None

    # ------------------------------------------------------------ building
    def _build(self, seed: int) -> Simulation:
        """Build the trial for ``seed`` (the scenario's spec with the agent's stand-in)."""
        base = scenario_spec(self.task, self.participant, self.duration, seed, self.protocol)
        self.spec_of_trial, self.replaced, self.period = agent_spec(
            base, self.keep, self.control_period, self.view_signals
        )
        self.baseline_spec = base
        previous: Simulation | None = getattr(self, "_sim", None)
        if previous is not None:
            previous.close_sinks()
        self._sim = sim = build_simulation(self.spec_of_trial)
        if sim._compiled is not None:  # this environment changes no part between its steps
            sim._compiled.keep()  # but the agent's command (refreshed) and through `sim`
        self.seed = seed
        agent = dict(sim.stack.entries)[AGENT]
        assert isinstance(agent, AgentCommand)
        self.agent = agent
        self.outputs: tuple[str, ...] = agent.outputs
        self.limits: np.ndarray = np.array([self._limit(o) for o in self.outputs])
        self._limits: tuple[float, ...] = tuple(self.limits.tolist())
        self.every = round(self.period / sim.timestep)
        self.end = round(self.spec_of_trial.duration / sim.timestep)
        first = registry.build({k: v for k, v in self.replaced[0].items() if k != "name"})
        self.reference = first.reference
        self.reference.on_grid(self.period)
        self.angle = sim.rig.sensor_index(first.angle_sensor)
        self._rows = self._references()
        self.hidden = HiddenFatigue(sim) if self.observe_fatigue else None
        return sim

    @property
    def sim(self) -> Simulation:
        """The episode's simulation. Reach its parts through this attribute to read or change them
        between steps: it tells the compiled loop, which keeps the parts' arrays between the
        agent's steps, to gather them again at the next step (:meth:`CompiledLoop.keep
        <fesmj.engine.compiled.CompiledLoop.keep>`), so an edit takes effect as in
        :meth:`Simulation.step <fesmj.engine.simulation.Simulation.step>`."""
        if self._sim._compiled is not None:
            self._sim._compiled.forget()
        return self._sim

    @property
    def observation_names(self) -> list[str]:
        """The name of each entry of the observation, in order (module docstring)."""
        refs = [
            f"reference/{q}@+{h:g}s" for h in (0.0, *self.lookahead) for q in ("angle", "velocity")
        ]
        hidden = [] if self.hidden is None else self.hidden.names
        return ["time_s", *(f"sensor/{n}" for n in self._sim.rig.sensor_names), *refs, *hidden]

    def _limit(self, output: str) -> float:
        stim = self._sim.stimulator
        if output in stim.channels:
            return float(stim.comfort_limits[stim.channels.index(output)])
        if output in self._sim.motor_names:
            return float(self._sim.model.actuator(output).ctrlrange[1])
        return float(min(stim.comfort_limits))

    def commands(self, action: Any) -> np.ndarray:
        """The commands (stimulator or motor units) an action asks for; a wrong shape or a
        non-finite value is a :class:`~fesmj.errors.ParameterError`."""
        return np.array(self._commands(action))

    def _commands(self, action: Any) -> list[float]:
        """:meth:`commands` as a list of floats: ``action[i] * scale[i]`` (float math on a few
        values: a third of numpy's cost on arrays this small, the same IEEE products)."""
        a = np.asarray(action, dtype=np.float64)
        values = a.tolist()
        # math.isfinite over a short list: a quarter of np.isfinite's cost per call
        if a.shape != (len(self._scale),) or not all(map(math.isfinite, values)):
            raise ParameterError(
                "action", action, f"{len(self.outputs)} finite values for {list(self.outputs)}"
            )
        return [v * s for v, s in zip(values, self._scale, strict=True)]

    def hold(self, commands: Sequence[float]) -> None:
        """The agent's stand-in holds ``commands`` (stimulator or motor units) from the next control
        step on (also in the compiled loop's kept arrays)."""
        self.agent.command(commands)
        if self._sim._compiled is not None:
            self._sim._compiled.refresh(self.agent.s)

    def actions(self, commands: Any) -> np.ndarray:
        """The action that asks for exactly ``commands`` (the inverse of :meth:`commands`):
        ``commands / limits``, moved by up to :data:`ULPS` units in the last place where the
        rounded product misses the command (``(c / L) * L`` differs from ``c`` by an ulp for about
        one command in six on the leg; some commands have no float factor at all: ``units=True``
        maps every command exactly)."""
        c = np.asarray(commands, dtype=np.float64)
        a = c / self.scale
        for i in np.nonzero(a * self.scale != c)[0]:
            a[i] = exact_factor(float(c[i]), float(self.scale[i]))
        return a

    # ------------------------------------------------------------ the Gymnasium interface
    def stream(self, sink: Any, path: str | None = None) -> Any:
        """Stream this episode to Rerun with the view of ``fesmj run --rerun``: ``sink`` a mode of
        :class:`~fesmj.view.rerun_sink.RerunSink` (``"save"`` to the ``.rrd`` at ``path``,
        ``"spawn"`` a viewer, ``"web"``), which gets the run's application id, 3D-view title and
        recording id, or a sink of your own; the sink (returned) is closed at the next reset or
        :meth:`close`. For the run's plots the agent's stand-in records the replaced controller's
        reference and error (``view_signals``, :class:`~fesmj.envs.agent.AgentCommand`): called
        before the episode's first step, this turns them on (the trial is rebuilt, with the same
        seed and the same first observation); later, the episode streams without those plots."""
        if not self.view_signals and self._sim.state.k == 0:
            self.view_signals = True
            self._build(self.seed)
            self._readings = sense(self._sim)
        if isinstance(sink, str):
            from fesmj.view.rerun_sink import RerunSink

            spec, scenario = self.spec_of_trial, self.task.scenario
            sink = RerunSink(
                sink,
                path if sink == "save" else None,
                app_id=f"fesmj-{scenario}",
                title=spec.tags.get("title", spec.rig.replace("_", " ")),
                recording_id=f"{scenario}-{spec.name}",
                fallback=path,
            )
        self._sim.add_sink(sink)
        return sink

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._sim.close_sinks()
        if seed is not None and seed != self.seed:
            self._build(seed)
        else:
            self._sim.reset()
        self._readings = sense(self._sim)
        return self._observation(), {"time_s": self._sim.time}

    def step(self, action):
        commands = self._commands(action)
        sim = self._sim
        sim._sync()  # a vector environment's batch may hold the simulation
        self.hold(commands)
        state = sim.state
        try:
            self._readings = sense(sim, min(self.every, self.end - state.k))
        except FesmjError as exc:
            obs = self._observation()
            return obs, 0.0, True, False, {"diverged": str(exc), "time_s": sim.time}
        obs = self._observation()
        fraction = [c / limit for c, limit in zip(commands, self._limits, strict=True)]
        reward = self.reward(obs, fraction)
        return obs, reward, False, state.k >= self.end, {"time_s": state.k * sim.timestep}

    def reward(self, observation: np.ndarray, fraction: Sequence[float] | np.ndarray) -> float:
        """The task's reward (module docstring) for ``observation`` after commands that were
        ``fraction`` of the limits; the mean of the squared fractions is ``math.fsum``'s
        correctly rounded sum over their count (plain float math: a tenth of ``np.mean``'s cost
        on a few values), the square of the scaled error ``x * x`` (correctly rounded, as numpy's
        square in :class:`~fesmj.envs.FesVectorEnv`'s batched step)."""
        error = float(observation[1 + len(self._readings)]) - self._readings[self.angle]
        values = fraction.tolist() if isinstance(fraction, np.ndarray) else fraction
        cost = math.fsum([f * f for f in values]) / len(values)
        x = error / ERROR_SCALE
        return -(x * x) - self.stimulation_cost * cost

    def _references(self) -> dict[int, list[float]]:
        """The reference part of the observation at every step an agent acts at, evaluated once
        per episode: ``[q_d, q_d']`` now (on the control grid, what a controller reads) and at each
        look-ahead."""
        ks = [*range(0, self.end, self.every), self.end]
        return {k: self._reference_row(k) for k in ks}

    def _reference_row(self, k: int) -> list[float]:
        t = k * self._sim.timestep
        q, qd, _ = self.reference.evaluate(np.array([t, *(t + h for h in self.lookahead)]))
        q[0], qd[0], _ = self.reference(t)
        return np.column_stack([q, qd]).ravel().tolist()

    def _observation(self) -> np.ndarray:
        """A new array each call (an agent may keep the last ones), built from one list of floats:
        half of ``np.concatenate``'s cost on these few values."""
        k = self._sim.state.k
        row = self._rows.get(k)
        if row is None:  # a step that stopped early (a failure)
            row = self._reference_row(k)
        values = [k * self._sim.timestep]
        values += self._readings
        values += row
        if self.hidden is not None:
            values += self.hidden.values()
        return np.array(values)

    def record(self) -> TrialRecord:
        """The episode's record so far (the columns of ``fesmj run``'s record.parquet)."""
        record = self._sim.record()
        record.meta.update(spec=self.spec_of_trial.to_dict(), trial=self.spec_of_trial.name)
        return record

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = Renderer(self._sim.model)
        return self._renderer.render(self._sim.data)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._sim.close_sinks()
