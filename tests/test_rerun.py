"""The .rrd a trial writes holds the scene and every signal, equal to the trial record; a failing
sink never costs the trial or its record."""

from __future__ import annotations

import math
import socket
import warnings

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from fesmj import Simulation
from fesmj.controllers import RISE
from fesmj.parts.trajectories import SumOfSinusoids
from fesmj.view.plot_groups import signal_group
from fesmj.view.rerun_sink import RerunSink

from .conftest import LEG, leg_stimulator


def read_rrd(path):
    """entity path -> {component column: list of per-row values}, plus the time column."""
    out: dict[str, dict[str, list]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = list(RrdReader(str(path)).stream())
    for chunk in chunks:
        batch = chunk.to_record_batch()
        table = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            column = batch.column(name)
            if pa.types.is_duration(column.type):  # seconds, without needing pandas for nanoseconds
                values = (column.cast(pa.int64()).to_numpy(zero_copy_only=False) * 1e-9).tolist()
            else:
                values = column.to_pylist()
            table.setdefault(name, []).extend(values)
    return out


def body_poses(data: dict, body: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, translations ``(n, 3)`` and quaternions ``(n, 4)``, xyzw) of body ``body``'s frames,
    in time order: the rows of the one poses entity ``world/body_poses`` whose child frame is the
    body's (``tf#/world/<body>``)."""
    entity = data["/world/body_poses"]
    frame = [c for c in entity if c.endswith("Transform3D:child_frame")][0]
    translation = [c for c in entity if c.endswith("Transform3D:translation")][0]
    quaternion = [c for c in entity if c.endswith("Transform3D:quaternion")][0]
    mine = [i for i, f in enumerate(entity[frame]) if f == [f"tf#/world/{body}"]]
    times = np.array([entity["time"][i] for i in mine], dtype=float)
    order = np.argsort(times, kind="stable")
    take = [mine[i] for i in order]
    return (
        times[order],
        np.array([entity[translation][i][0] for i in take], dtype=float).reshape(-1, 3),
        np.array([entity[quaternion][i][0] for i in take], dtype=float).reshape(-1, 4),
    )


def _signal_rows(data: dict, group: str) -> tuple[np.ndarray, np.ndarray]:
    """Times and ``(rows, series)`` values of the plot group entity ``signals/<group>``, in time
    order."""
    entity = data[f"/signals/{group}"]
    column = [c for c in entity if c.endswith("Scalars:scalars")][0]
    times = np.array(entity["time"], dtype=float)
    order = np.argsort(times, kind="stable")
    return times[order], np.array(entity[column], dtype=float)[order]


def _assert_geoms_drawn_where_mujoco_has_them(m, data) -> None:
    """Every visible geom is one instance of its body's shape batch: its colour, and for a welded
    body's geom (drawn in world coordinates) MuJoCo's ``geom_xpos`` as its centre."""
    import mujoco

    from fesmj.view.rerun_scene import body_moves
    from fesmj.view.scene_geometry import geom_batches, geom_color

    moving = frozenset(b for b in range(1, m.nbody) if body_moves(m, b))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    drawn = 0
    for entity, geoms in geom_batches(m, moving).items():
        shown = [g for g in geoms if geom_color(m, g) is not None]
        if not shown:
            assert f"/{entity}" not in data, entity
            continue
        table = data[f"/{entity}"]
        colors = next(v for c, v in table.items() if c.endswith(":colors"))[0]
        rgba = [int.from_bytes(bytes(geom_color(m, g)), "big") for g in shown]
        assert colors == rgba, entity
        centers = [v for c, v in table.items() if c.endswith(":centers")]
        if entity.startswith("world/fixed_geometry/") and centers:  # (a plane's is below it)
            solid = [
                i for i, g in enumerate(shown) if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
            ]
            np.testing.assert_allclose(
                np.array(centers[0][0])[solid], d.geom_xpos[shown][solid], atol=1e-6
            )
        drawn += len(shown)
    assert drawn == sum(geom_color(m, g) is not None for g in range(m.ngeom))


def leg_rise(participant) -> Simulation:
    """The leg extension machine tracking paper 002's two-period trajectory with RISE."""
    reference = SumOfSinusoids(math.radians(10), math.radians(50), (4.0, 6.0))
    controller = RISE(reference, ks=16.0, alpha1=2.0, alpha2=2.0, beta=10.0)
    return Simulation(LEG, participant, leg_stimulator(), controller)


def test_rrd_holds_scene_and_signals_equal_to_the_record(leg_participant, tmp_path):
    path = tmp_path / "trial.rrd"
    sim = leg_rise(leg_participant)
    sink = RerunSink("save", path, pose_rate=50.0)
    sim.add_sink(sink)
    record = sim.run(3.0)
    sim.close_sinks()
    data = read_rrd(path)

    # the 3D scene: static geometry of the machine and the leg, streamed poses, the muscle's tendon
    for entity in (
        "/world/fixed_geometry/boxes",  # the machine's frame and seat, welded: world coordinates
        "/world/shank/capsules",  # a moving body's geoms, one entity per shape type
        "/world/weight_plates/cylinders",
        "/world/lever/capsules",
        "/world/tendons",
        "/world/body_poses",
    ):
        assert entity in data, entity
    _assert_geoms_drawn_where_mujoco_has_them(sim.model, data)
    assert len(body_poses(data, "shank")[0]) == 150  # 3 s at 50 Hz
    # every signal of the record, in its plot group, as its min/max envelope over 20 ms buckets
    # (angles shown in degrees): per bucket two rows at its first and last sample time, holding
    # the bucket's extremes in the order they came
    names, units = list(record.columns), record.meta["units"]
    expected = {signal_group(n, None, units.get(n, "")) for n in names} - {"", "stimulation"}
    assert set(sink.groups) == expected | {"stimulation"}  # the leg's pattern has no gates
    assert sink.bucket == 20
    for group, indices in sink.groups.items():
        times, rows = _signal_rows(data, group)
        buckets = len(record.time) // 20
        edges = np.column_stack([record.time[::20], record.time[19::20]]).reshape(-1)
        np.testing.assert_allclose(times, edges, atol=1e-9, err_msg=group)
        for j, name in enumerate(names[i] for i in indices):
            shown = (
                np.degrees(record[name]) if units.get(name) in ("rad", "rad/s") else record[name]
            ).reshape(buckets, 20)
            pairs = rows[:, j].reshape(buckets, 2)
            np.testing.assert_array_equal(pairs.min(axis=1), shown.min(axis=1), err_msg=name)
            np.testing.assert_array_equal(pairs.max(axis=1), shown.max(axis=1), err_msg=name)
            low_first = shown.argmin(axis=1) <= shown.argmax(axis=1)
            np.testing.assert_array_equal(
                pairs[:, 0], np.where(low_first, shown.min(axis=1), shown.max(axis=1))
            )
    # each plot's style rides on the first row of its values (no chunk of its own)
    tracking = data["/signals/tracking"]
    assert tracking["SeriesLines:names"][0] == ["knee_angle", "rise/q_d"]
    assert tracking["time"][0] == 0.0 and set(map(str, tracking["SeriesLines:names"][1:])) == {
        "None"
    }
    assert [names[i] for i in sink.groups["tracking"]] == [
        "sensor/knee_angle",
        "controller/rise/q_d",
    ]
    assert [names[i] for i in sink.groups["error"]] == ["controller/rise/error"]
    assert {
        "/signals/tracking",
        "/signals/error",
        "/signals/angle",
        "/signals/stimulation",
        "/signals/activation",
        "/signals/fatigue",
        "/signals/force",
        "/signals/torque",
    } <= set(data)


class BrokenViewer:
    def start(self, sim):
        pass

    def write(self, block):
        raise ConnectionError("viewer went away")

    def close(self):
        raise ConnectionError("still gone")


def test_a_failing_sink_is_dropped_and_the_trial_goes_on(leg_participant, caplog):
    sim = Simulation(LEG, leg_participant, leg_stimulator())
    sim.add_sink(BrokenViewer())
    record = sim.run(1.0)
    sim.close_sinks()
    assert len(record.time) == 1000 and not sim.sinks
    assert "viewer went away" in caplog.text


def test_controllers_choose_the_plot_of_their_signals(leg_participant, tmp_path):
    from fesmj.controllers import PD

    class GroupedPD(PD):
        plot_groups = {"error": "errors", "error_rate": "errors"}

    sim = Simulation(
        LEG,
        leg_participant,
        leg_stimulator(),
        GroupedPD(SumOfSinusoids(0.2, 0.8, (4.0,)), 90.0, 20.0, 30.0),
    )
    sink = RerunSink("save", tmp_path / "g.rrd")
    sim.add_sink(sink)
    sim.run(0.5)
    sim.close_sinks()
    assert [sink.names[i] for i in sink.groups["errors"]] == [
        "controller/pd/error",
        "controller/pd/error_rate",
    ]
    assert "controller/pd/q_d" in [sink.names[i] for i in sink.groups["tracking"]]
    assert "/signals/errors" in read_rrd(tmp_path / "g.rrd")


FAKE_VIEWERS = {
    # exits before it listens: a viewer that cannot start
    "exits-at-once": (
        "import sys; print('Error: cannot open the display', file=sys.stderr); sys.exit(1)"
    ),
    # listens, then exits as it opens its window (a viewer without a usable GPU does this)
    "dies-after-listening": (
        "import socket, sys, time; s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, "
        "socket.SO_REUSEADDR, 1); "
        "s.bind(('127.0.0.1', int(sys.argv[sys.argv.index('--port') + 1])));"
        " s.listen(); time.sleep(0.2); print('Error: app creation error: no GPU', file=sys.stderr);"
        " sys.exit(1)"
    ),
}


@pytest.mark.parametrize("behaviour", FAKE_VIEWERS)
def test_a_viewer_that_cannot_open_falls_back_to_saving(behaviour, tmp_path, monkeypatch, capsys):
    """The hang of issue #11: a spawned viewer that dies must not hold the run; the run saves the
    recording instead and says why, within seconds."""
    import sys
    import time

    from fesmj.experiment import registry
    from fesmj.experiment.scenario import RunOptions
    from fesmj.view import rerun_sink as viz
    from fesmj.view import viewer

    fake = tmp_path / "rerun"
    fake.write_text(f"#!{sys.executable}\n{FAKE_VIEWERS[behaviour]}\n")
    fake.chmod(0o755)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(viewer, "rerun_executable", lambda: str(fake))
    monkeypatch.setattr(viz, "display_problem", lambda: None)
    monkeypatch.setattr(viz, "native_viewer", lambda bind: viewer.NativeViewer(bind, port))
    start = time.monotonic()
    registry.table("scenario")["leg-tracking"].run(
        RunOptions(
            rerun="spawn",
            duration=0.5,
            out=tmp_path / "out",
            progress=False,
            executor="serial",
            figures=False,
        )
    )
    assert time.monotonic() - start < 30
    err = capsys.readouterr().err
    folder = (tmp_path / "out" / "leg-tracking" / "latest").resolve()
    assert (
        "rerun spawn:" in err
        and "Error:" in err
        and f"saving the recording to {folder / 'leg-tracking.rrd'}" in err
    )
    assert "/signals/angle" in read_rrd(folder / "leg-tracking.rrd")
    assert (folder / "rise-subject3-rl" / "record.json").is_file()


def test_an_unusable_display_finishes_and_saves(tmp_path):
    """``DISPLAY`` set to a display nobody serves, the default run saves instead of spawning."""
    import os
    import subprocess
    import sys

    env = dict(
        os.environ,
        DISPLAY=":55",
        PATH=f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}",
    )
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fesmj.cli",
            "run",
            "leg-tracking",
            "--duration",
            "1",
            "--no-figures",
            "--out",
            str(tmp_path),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "no X server answers on DISPLAY=:55" in proc.stderr
    assert (tmp_path / "leg-tracking" / "latest" / "leg-tracking.rrd").stat().st_size > 0
    assert (tmp_path / "leg-tracking" / "latest" / "rise-subject3-rl" / "record.parquet").is_file()


def _frames(entity: dict, component: str) -> tuple[np.ndarray, list]:
    """The temporal rows of one component of an entity read back by :func:`read_rrd`, in time order
    (static rows carry no time)."""
    column = [c for c in entity if c.endswith(component)][0]
    times = np.array(entity["time"], dtype=float)
    values = entity[column][-len(times) :]
    order = np.argsort(times, kind="stable")
    return times[order], [values[i] for i in order]


@pytest.mark.parametrize("signal_rate", [0.0, 50.0], ids=["full-rate", "envelope"])
@pytest.mark.parametrize("rig", ["leg", "tricycle"])
def test_rrd_holds_every_sample_and_every_frame(rig, signal_rate, leg_participant, tmp_path):
    """Streamed in batches that straddle the record's blocks and the envelope's buckets (710 rows
    per send, 1000-row blocks, the rest sent at close): at full rate every scalar sample once per
    signal; as an envelope two rows per 20-step bucket (a last partial bucket too), at the
    bucket's first and last sample times; the 3D frames at pose_rate, each pose the forward
    kinematics of the recorded joint positions, each tendon its MuJoCo path."""
    import mujoco

    if rig == "leg":
        sim = Simulation(
            LEG,
            leg_participant,
            leg_stimulator(),
            RISE(
                SumOfSinusoids(math.radians(10), math.radians(50), (4.0, 6.0)),
                ks=16.0,
                alpha1=2.0,
                alpha2=2.0,
                beta=10.0,
            ),
        )
        duration = 2.51
    else:
        from fesmj.experiment.scenario import RunOptions
        from fesmj.experiment.trial import build_simulation
        from fesmj.scenarios.tricycle.cadence import plan

        sim = build_simulation(plan(RunOptions(duration=1.2))[0])
        duration = 1.2
    path = tmp_path / f"{rig}.rrd"
    sink = RerunSink("save", path, pose_rate=30.0, signal_rate=signal_rate, send_every=710)
    sim.add_sink(sink)
    record = sim.run(duration)
    sim.close_sinks()
    data = read_rrd(path)
    rows = len(record.time)
    assert rows == round(duration / sim.timestep)
    if signal_rate:
        starts = np.arange(0, rows, sink.bucket)
        ends = np.minimum(starts + sink.bucket, rows) - 1
        expected = np.column_stack([record.time[starts], record.time[ends]]).reshape(-1)
    else:
        expected = record.time
    for group, indices in sink.groups.items():
        times, values = _frames(data[f"/signals/{group}"], "Scalars:scalars")
        assert len(times) == len(expected), group  # every sample or bucket, none twice
        assert all(len(v) == len(indices) for v in values)
        np.testing.assert_allclose(times, expected, atol=1e-9)
    every = round(1.0 / (30.0 * sim.timestep))  # 33 steps: 30 Hz of simulated time
    frames = np.arange(0, rows, every)
    m, d = sim.model, mujoco.MjData(sim.model)
    qpos = np.column_stack([record[f"joint/{n}"] for n in sim.rig.qpos_names])
    assert qpos.shape[1] == m.nq
    moving = [m.body(b).name for b in sink._moving]
    tendons = [t for t in range(m.ntendon) if m.tendon_num[t] > 1]
    assert moving and tendons
    poses = {name: body_poses(data, name) for name in moving}
    times, strips = _frames(data["/world/tendons"], "LineStrips3D:strips")
    np.testing.assert_allclose(times, record.time[frames], atol=1e-9)
    assert all(len(row) == len(tendons) for row in strips)  # one strip per tendon and frame
    for name in moving:
        np.testing.assert_allclose(poses[name][0], record.time[frames], atol=1e-9, err_msg=name)
    for k in (0, len(frames) // 2, len(frames) - 1):
        d.qpos[:] = qpos[frames[k]]
        mujoco.mj_fwdPosition(m, d)
        for name in moving:
            b = m.body(name).id
            np.testing.assert_allclose(poses[name][1][k], d.xpos[b], atol=1e-6, err_msg=name)
            np.testing.assert_allclose(
                poses[name][2][k], d.xquat[b][[1, 2, 3, 0]], atol=1e-6, err_msg=name
            )
        for j, t in enumerate(tendons):
            adr, num = d.ten_wrapadr[t], d.ten_wrapnum[t]
            np.testing.assert_allclose(
                strips[k][j], d.wrap_xpos.reshape(-1, 3)[adr : adr + num], atol=1e-6
            )


def test_bad_sink_arguments_are_typed_errors(tmp_path):
    from fesmj.errors import ParameterError

    for bad in (0, 2.5, "5"):
        with pytest.raises(ParameterError, match="send_every"):
            RerunSink("save", tmp_path / "x.rrd", send_every=bad)
    with pytest.raises(ParameterError, match="rerun mode"):
        RerunSink("film", tmp_path / "x.rrd")
    for bad in (("sensor/load_cell", 20.0), ("sensor/load_cell", math.nan, "x"), ("c", "1", "x")):
        with pytest.raises(ParameterError, match="rerun levels"):
            RerunSink("save", tmp_path / "x.rrd", levels=[bad])


def test_a_trials_levels_are_read_from_its_tags_and_a_bad_entry_is_a_typed_error():
    from fesmj.errors import ParameterError
    from fesmj.view.plot_groups import levels_of

    tags = {"levels": {"target": ["sensor/load_cell", 20], "80 %": ["sensor/load_cell", "m", 0.8]}}
    assert levels_of(tags) == [("sensor/load_cell", 20.0, "target")]  # no metrics: not measured
    assert levels_of(tags, {"m": 10.0})[1] == ("sensor/load_cell", 8.0, "80 %")
    for bad in (["sensor/load_cell"], ["sensor/load_cell", "20"], [1.0, 2.0], "20", [None, "m", 1]):
        with pytest.raises(ParameterError, match=r'tags\["levels"\]\["target"\]'):
            levels_of({"levels": {"target": bad}})


def test_error_plots_get_a_range_with_several_ticks():
    """An error plot's y range: zero and the data included, 2 to 8 labels of Rerun's plots
    (multiples of a power of ten) inside, not one "0" (an error of +-8 deg, auto-ranged,
    got only "0": 1-deg labels too dense for its panel, 10-deg ones outside)."""
    from fesmj.view.plot_extents import error_range

    assert error_range(-8.0, 3.0) == (-12.0, 4.0)  # labels -10, 0
    assert error_range(-8.5, 8.2) == (-12.0, 12.0)  # -10, 0, 10
    assert error_range(0.0, 0.3) == (0.0, 0.32)  # 0, 0.1, 0.2, 0.3
    assert error_range(0.0, 115.0) == (0.0, 140.0)  # 0, 100
    assert error_range(0.0, 0.0) == (-1.0, 1.0)
    assert error_range(float("nan"), float("nan")) == (-1.0, 1.0)
    rng = np.random.default_rng(3)
    lows, highs = -(10.0 ** rng.uniform(-3, 3, 300)), 10.0 ** rng.uniform(-3, 3, 300)
    for low, high in zip(lows, highs, strict=True):
        for case in ((low, high), (0.0, high), (low, 0.0)):
            lo, hi = error_range(*case)
            assert lo <= min(case[0], 0.0) and hi >= max(case[1], 0.0)
            step = 10.0 ** math.ceil(math.log10((hi - lo) / 8.0))  # the labels' step
            labels = [k for k in range(-9, 10) if lo <= k * step <= hi]
            assert 2 <= len(labels) <= 8, (case, lo, hi, labels)


def test_stimulation_gates_have_a_plot_apart_from_the_commands():
    """On the tricycle the crank-angle windows and the controllers' normalised inputs (0-1) are in
    ``gates``, the stimulator's commands and delivered values (us) alone in ``stimulation``."""
    from fesmj.experiment.scenario import RunOptions
    from fesmj.experiment.trial import build_simulation
    from fesmj.scenarios.tricycle.cadence import plan
    from fesmj.view.plot_groups import PALETTE, series_style, signal_groups

    sim = build_simulation(plan(RunOptions(duration=0.1))[0])
    names = sim.recorder.names
    groups, units, _ = signal_groups(names, sim.stack.plot_groups(), sim.column_units())
    assert all(names[i].startswith("stim/") for i in groups["stimulation"])
    assert units["stimulation"] == "us"
    assert "pattern/sigma_quadriceps_left" in [names[i] for i in groups["gates"]]
    style = series_style([names[i] for i in groups["estimates"]], True)
    colors = style.as_component_batches()
    assert len(groups["estimates"]) <= len(PALETTE) and colors
    shown = [c for c in colors if "color" in str(c.component_descriptor()).lower()][0]
    assert len(set(shown.as_arrow_array().to_pylist())) == len(groups["estimates"])


def _blueprint_views(path) -> dict[str, dict[str, list]]:
    """View title -> its blueprint components (``PlotLegend:*``, ``ScalarAxis:*``) in the
    ``.rrd`` at ``path``, read as a viewer gets them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(str(path))
        chunks = [c for store in reader.blueprints() for c in reader.stream(store=store)]
    entities: dict[str, dict[str, list]] = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        entity = entities.setdefault(str(chunk.entity_path), {})
        for name in batch.schema.names:
            entity[name.split(":", 1)[-1] if "ViewBlueprint" in name else name] = batch.column(
                name
            ).to_pylist()[-1]
    views = {}
    for path_, entity in entities.items():
        if "display_name" in entity:
            props = {
                k: v
                for sub, comps in entities.items()
                if sub.startswith(path_ + "/")
                for k, v in comps.items()
                if k.startswith(("PlotLegend:", "ScalarAxis:"))
            }
            views[entity["display_name"][0]] = props
    return views


def test_a_saved_file_gets_its_layout_from_what_was_drawn(leg_participant, tmp_path):
    """The blueprint of a saved ``.rrd`` (written when it closes, from the values sent): the error
    plot's y range is :func:`error_range` of the error drawn, its legend hidden (one series, named
    in the title), the tracking plot's legend in a corner; the layout is the one a viewer opens."""
    from fesmj.view.plot_extents import error_range

    path = tmp_path / "trial.rrd"
    sim = leg_rise(leg_participant)
    sink = RerunSink("save", path)
    sim.add_sink(sink)
    sim.run(1.5)
    sim.close_sinks()
    views = _blueprint_views(path)
    _, error = _signal_rows(read_rrd(path), "error")
    expected = error_range(float(error.min()), float(error.max()))
    assert views["error (deg)"]["ScalarAxis:range"] == [list(expected)]
    assert views["error (deg)"]["PlotLegend:visible"] == [False]
    assert views["tracking (deg)"]["PlotLegend:corner"][0] in (1, 2, 3, 4)
    assert "ScalarAxis:range" not in views["tracking (deg)"]


def test_a_legend_goes_to_the_corner_its_curves_leave_free():
    """:meth:`PlotExtents.corner`: a cadence rising to a plateau leaves the bottom right free (the
    tracking default); a response that decays to the bottom takes its legend to the top right;
    nothing drawn keeps the preferred corner."""
    from fesmj.view.plot_extents import PlotExtents

    times = np.linspace(0.0, 30.0, 3000)
    rising = np.column_stack([30 * (1 - np.exp(-times / 3)), 30 * (1 - np.exp(-times / 4))])
    decaying = np.column_stack([30 * np.exp(-times / 3), 20 * np.exp(-times / 2)])
    extents = PlotExtents()
    extents.add("rise", times, rising)
    extents.add("decay", times, decaying)
    assert extents.corner("rise", None, "RightBottom") == "RightBottom"
    assert extents.corner("rise", None, "RightTop") == "RightBottom"
    assert extents.corner("decay", None, "RightBottom") == "RightTop"
    assert extents.corner("empty", None, "LeftTop") == "LeftTop"
    assert extents.extent("rise") == (float(rising.min()), float(rising.max()))


def test_a_plot_of_one_series_names_it_in_its_title(tmp_path):
    """No legend on a one-series plot: the title says what it is when the plot's name does not
    (the asynchronous trials' torque in the tracking plot), and stays as it is when it does."""
    import rerun as rr

    from fesmj.view.rerun_scene import blueprint

    names = [
        "time",
        "sensor/load_cell",
        "controller/rise/error",
        "stim/ch1/command",
        "stim/ch2/command",
    ]
    groups = {"tracking": [1], "error": [2], "stimulation": [3, 4]}
    units = {"tracking": "N m", "error": "deg", "stimulation": "mA"}
    path = tmp_path / "layout.rrd"
    rec = rr.RecordingStream("layout")
    rec.save(path, default_blueprint=blueprint(None, "t", groups, units, names=names))
    rec.disconnect()
    views = _blueprint_views(path)
    assert set(views) == {"tracking: load_cell (N m)", "error (deg)", "stimulation (mA)"}
    assert views["tracking: load_cell (N m)"]["PlotLegend:visible"] == [False]
    assert views["stimulation (mA)"]["PlotLegend:corner"] == [2]  # RightTop, no data to judge
    leveled = tmp_path / "leveled.rrd"  # a level beside the one series: a legend names both
    rec = rr.RecordingStream("layout")
    layout = blueprint(None, "t", groups, units, names=names, levels={"tracking": 1})
    rec.save(leveled, default_blueprint=layout)
    rec.disconnect()
    assert "PlotLegend:visible" not in _blueprint_views(leveled)["tracking (N m)"]


def test_a_level_is_a_named_line_in_the_plot_of_its_signal(leg_participant, tmp_path):
    """A level given to the sink (a desired angle of the knee, deg in the view) is one grey line
    from the trial's start to its end under the plot of its column, named in that plot's legend;
    a level of a column no plot shows is left out; ``fesmj view``'s full-rate file draws the
    levels the trial measured too."""
    from fesmj.view.command import write_full_rate

    path = tmp_path / "trial.rrd"
    sim = leg_rise(leg_participant)
    levels = [
        ("sensor/knee_angle", math.radians(30.0), "30 deg"),
        ("no/such_column", 1.0, "never drawn"),
    ]
    sink = RerunSink("save", path, levels=levels)
    sim.add_sink(sink)
    sim.run(0.5)
    sim.close_sinks()
    data = read_rrd(path)
    assert [e for e in data if "/level_" in e] == ["/signals/tracking/level_0"]
    level = data["/signals/tracking/level_0"]
    values = [v for c, vs in level.items() if c.endswith("Scalars:scalars") for v in vs]
    assert np.allclose(values, [[30.0], [30.0]])
    record = sim.record()
    assert level["time"] == [0.0, pytest.approx(float(record.time[-1]))]  # the last row's time
    names = [v for c, vs in level.items() if c.endswith("SeriesLines:names") for v in vs]
    assert names == [["30 deg"], None]  # the style on the first row, in the values' chunk
    record.meta["spec"] = {
        "tags": {"levels": {"half the peak": ["sensor/knee_angle", "peak", 0.5]}}
    }
    record.metrics["peak"] = math.radians(40.0)
    full = tmp_path / "full.rrd"
    write_full_rate(record, full)
    drawn = read_rrd(full)["/signals/tracking/level_0"]
    values = [v for c, vs in drawn.items() if c.endswith("Scalars:scalars") for v in vs]
    assert np.allclose(values, [[20.0], [20.0]])


def test_a_geom_that_changes_colour_is_redrawn_from_then_on(leg_participant, tmp_path):
    """The geoms are drawn at time 0 of the timeline, not as static data (which would shadow any
    later change): a colour set during the trial re-draws the geom's batch at that time, and the
    next trial of the same model reuses the same ready chunks."""
    from fesmj.view.scene_geometry import scene_of

    path = tmp_path / "trial.rrd"
    sim = leg_rise(leg_participant)
    sim.add_sink(RerunSink("save", path))
    sim.run(0.2)
    sim.set_geom_rgba("plate_1", [1.0, 0.0, 0.0, 1.0])
    sim.run(0.2)
    sim.close_sinks()
    plates = read_rrd(path)["/world/weight_plates/cylinders"]
    assert plates["time"] == pytest.approx([0.0, 0.2])
    colors = plates["Cylinders3D:colors"]
    assert colors[1][0] == 0xFF0000FF and colors[0][0] != colors[1][0]
    assert scene_of(sim.model) is scene_of(sim.model)
    assert scene_of(sim.model).chunks[0].entity_path == "/world"


def test_tendon_strips_follow_wrap_counts_that_change_between_frames():
    """Each frame's strip of each tendon is MuJoCo's wrap points ``adr .. adr + num`` of that
    frame, also when a tendon wraps around more or fewer sites from one frame to the next."""
    from fesmj.view.scene_columns import tendon_columns

    rng = np.random.default_rng(3)
    n, nwrap = 5, 9
    wrap = rng.normal(size=(n, nwrap, 3))
    adr = np.array([[0, 3, 6]] * n)
    num = rng.integers(2, 4, size=(n, 3))
    columns = tendon_columns(
        np.arange(n) * 0.1, wrap, adr, num, [0, 2], np.zeros((n, 2, 4), dtype=np.uint32)
    )["columns"]
    strips = columns[0].as_arrow_array().to_pylist()  # per frame, its strips
    for r in range(n):
        for j, t in enumerate([0, 2]):
            expected = wrap[r, adr[r, t] : adr[r, t] + num[r, t]].astype(np.float32)
            np.testing.assert_array_equal(np.array(strips[r][j], dtype=np.float32), expected)


def test_a_file_rerun_cannot_open_leaves_no_rrd_and_costs_no_trial(
    leg_participant, tmp_path, monkeypatch, caplog
):
    """The file sink opens in a thread while the trial starts; when it fails, the sink says so
    where it is next used (dropped with a warning, the trial and its record go on) and removes
    the file it had created, so no empty or partial ``.rrd`` is left."""
    import rerun as rr

    def fail(self, path, **kw):
        raise OSError("no space left on device")

    monkeypatch.setattr(rr.RecordingStream, "save", fail)
    sim = leg_rise(leg_participant)
    sim.add_sink(RerunSink("save", tmp_path / "trial.rrd"))
    record = sim.run(0.2)
    sim.close_sinks()
    assert len(record.time) == 200
    assert sim.sinks == []
    assert list(tmp_path.iterdir()) == []
    assert "could not open" in caplog.text


def _blueprint_parts(path) -> list[tuple[str, str, str]]:
    """Every blueprint component of the ``.rrd`` at ``path`` as (entity, component, last value),
    view and container ids left out, sorted: what a viewer applies, whatever the ids."""
    import re

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(str(path))
        chunks = [c for store in reader.blueprints() for c in reader.stream(store=store)]
    uuid = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
    out = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if not name.startswith(("rerun.controls", "log_", "blueprint")):
                value = repr(batch.column(name).to_pylist()[-1])
                if name == "ViewportBlueprint:root_container":  # the root's id, as bytes
                    value = "*"
                out.append((uuid.sub("*", str(chunk.entity_path)), name, uuid.sub("*", value)))
    return sorted(out)


def test_a_saved_layout_sent_as_ready_parts_equals_rerun_s_own(
    leg_participant, tmp_path, monkeypatch
):
    """The second trial of a rig in a process sends its layout as the first one's ready chunks
    with its own legends and error axis (:mod:`fesmj.view.ready_blueprint`): the file's blueprint
    holds the same entities and values as one sent by Rerun's ``send_blueprint`` from the
    :class:`rerun.blueprint.Blueprint` itself."""
    import fesmj.view.rerun_sink as rerun_sink

    def trial(path, duration):
        sim = leg_rise(leg_participant)
        sim.add_sink(RerunSink("save", path))
        sim.run(duration)
        sim.close_sinks()

    trial(tmp_path / "first.rrd", 0.3)
    trial(tmp_path / "ready.rrd", 1.5)  # other data: other error range and legends
    monkeypatch.setattr(rerun_sink, "ready_blueprint", lambda key, layout: layout)
    trial(tmp_path / "rerun.rrd", 1.5)
    ready, own = _blueprint_parts(tmp_path / "ready.rrd"), _blueprint_parts(tmp_path / "rerun.rrd")
    assert len(ready) > 40 and ready == own
    assert _blueprint_views(tmp_path / "ready.rrd") == _blueprint_views(tmp_path / "rerun.rrd")
    assert (
        _blueprint_views(tmp_path / "ready.rrd")["error (deg)"]["ScalarAxis:range"]
        != (_blueprint_views(tmp_path / "first.rrd")["error (deg)"]["ScalarAxis:range"])
    )
