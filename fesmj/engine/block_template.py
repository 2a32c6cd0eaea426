"""The template of the compiled loop's block function: one physics step as the plan describes it
(:mod:`fesmj.engine.plan`), the sections that depend on the trial's parts left as placeholders.

:class:`fesmj.engine.compiled_source.Layout` fills it: a line holding only ``{section}`` becomes
that section's generated lines (none, for a section the trial has no part for); ``{name}``
elsewhere becomes an entry of the int array ``O`` (an offset or a size read at run time) or the
name of an array view. The block returns ``r`` (rows written) with ``EXIT[0]`` the step it stopped
at and ``EXIT[2]`` why: 0 ``stop`` reached, 1 an event may fire after this step's sensors, 2 a
controller's output is not finite (``EXIT[3]``: which), 3 a channel command is not finite.
"""

BLOCK = """\
def block(m, d, k, stop, ev, resume, P, S, EXIT, REF, RB, NOISE, ROW, r, dt, O, EV, \
sensordata, ctrl, act, alen, avel, qpos, qvel, qfrc_applied, qfrc_actuator, DUE):
{views}
    while k < stop:
        t = k * dt
        smp = k % {sample_every} == 0
        if resume == 0:
            mj_step1(m, d)
            if smp:
                for i in range({n_sensors}):
                    {readings}[i] = sensordata[i]
{measurements}
                if k == ev:
                    EXIT[0] = k
                    EXIT[2] = 1
                    return r
        resume = 0
        if smp:
{controllers}
{pattern}
        if k >= {stimulator_state}[0]:
{pulses}
{muscles}
{passive}
        ROW[r, 0] = t
        for i in range({n_recorded}):
            ROW[r, 1 + i] = S[i]
        for i in range({n_channels}):
            ROW[r, {delivered_column} + i] = {stimulator_state}[{delivered_state} + i]
        for i in range({n_motors}):
            ROW[r, {motors_column} + i] = {motor_values}[i]
        for i in range({nq}):
            ROW[r, {positions_column} + i] = qpos[i]
        for i in range({nv}):
            ROW[r, {velocities_column} + i] = qvel[i]
        mj_step2(m, d)
        for i in range({nv_after}):
            ROW[r, {torques_column} + i] = qfrc_actuator[i]
        r += 1
        k += 1
    EXIT[0] = k
    EXIT[2] = 0
    return r"""


#: N simulations of the block's structure in one call (:class:`fesmj.engine.batch.Batch`):
#: ``ARGS[i]`` holds simulation i's arrays (the block's arguments but the step indices). Simulation
#: i runs when ``WANT[i]`` and ``HELD[i]``, ``N[i] >= 1`` and its target ``K[i] + N[i]`` is at most
#: ``LIMIT[i]`` and a sensor sample: ``CMD[i]`` goes into its ``S`` at ``AT[i]``, its block runs to
#: the target's sensors (``K[i]``, ``FILL[i]``, ``RESUME[i]`` updated) and ``READ[i]`` gets its
#: readings (``S`` begins with them). ``STATUS[i]``: 0 not run, 1 run, 2 run and a chunk ended at
#: its target, 3 stopped early (a non-finite output or command: its ``EXIT``). ``batch_args`` and
#: ``batch_set`` make and change the typed list of ``ARGS`` in compiled (disk-cached) code: typed
#: lists built from Python compile their methods in every process (about 0.5 s).
BATCH = """\
@numba.njit(cache=True)
def batch(ARGS, WANT, HELD, LIMIT, N, K, RESUME, FILL, dt, CMD, AT, READ, chunk, every, STATUS):
    for i in range(len(ARGS)):
        STATUS[i] = 0
        target = K[i] + N[i]
        if not (WANT[i] and HELD[i]) or N[i] < 1 or target > LIMIT[i] or target % every != 0:
            continue
        entry = ARGS[i]
        m, d, P, S, EXIT, REF, RB, NOISE, ROW, O, EV = entry[:11]
        s0, s1, s2, s3, s4, s5, s6, s7, s8, s9 = entry[11:]
        a = AT[i]
        for j in range(CMD.shape[1]):
            S[a + j] = CMD[i, j]
        FILL[i] = block(
            m, d, K[i], target + 1, target, RESUME[i], P, S, EXIT, REF, RB, NOISE, ROW, FILL[i],
            dt, O, EV, s0, s1, s2, s3, s4, s5, s6, s7, s8, s9
        )
        K[i] = EXIT[0]
        for j in range(READ.shape[1]):
            READ[i, j] = S[j]
        if EXIT[2] == 1 and EXIT[0] == target:
            RESUME[i] = 1
            STATUS[i] = 2 if target % chunk == 0 else 1
        else:
            STATUS[i] = 3


@numba.njit(cache=True)
def batch_args(entry, n):
    args = numba.typed.List()
    for _ in range(n):
        args.append(entry)
    return args


@numba.njit(cache=True)
def batch_set(args, i, entry):
    args[i] = entry
"""


def fill(template: str, sections: dict[str, list[str]], values: dict[str, str]) -> list[str]:
    """The template's lines with each ``{section}`` line replaced by that section's lines and every
    other ``{name}`` by ``values[name]``; a block left empty by its sections (``if smp:`` of a
    trial with no controllers and a pattern without code) gets a ``pass``
    (:func:`close_empty_blocks`)."""
    out: list[str] = []
    for line in template.splitlines():
        key = line.strip()
        if key.startswith("{") and key.endswith("}") and key[1:-1] in sections:
            out += sections[key[1:-1]]
        else:
            out.append(line.format(**values))
    return close_empty_blocks(out)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def close_empty_blocks(lines: list[str]) -> list[str]:
    """``lines`` with a ``pass`` in every block whose opening line (ending in ``:``) is followed by
    no deeper-indented statement: valid Python whatever sections came out empty. Lines of a trial
    whose blocks all have statements are returned unchanged (the same source, the same cache
    key)."""
    out: list[str] = []
    for i, line in enumerate(lines):
        out.append(line)
        if not line.rstrip().endswith(":") or line.lstrip().startswith("#"):
            continue
        body = next((n for n in lines[i + 1 :] if n.strip() and not n.lstrip().startswith("#")), "")
        if _indent(body) <= _indent(line):
            out.append(" " * (_indent(line) + 4) + "pass")
    return out
