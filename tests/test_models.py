"""Every rig: compiles in MuJoCo and dm_control, is fully named, survives random stimulation, keeps
its golden size; the leg's moment arm has the size of a human patellar tendon's."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from fesmj import OpenLoop, Simulation, Stimulator, list_participants, load_participant
from fesmj.models import list_models, models_dir

from .golden.regenerate import model_sizes

SCENES = sorted(models_dir().glob("*/scene.xml"))
GOLDEN = json.loads((Path(__file__).parent / "golden" / "models.json").read_text())
_NAMED = [
    ("body", "nbody", 1),
    ("joint", "njnt", 0),
    ("geom", "ngeom", 0),
    ("site", "nsite", 0),
    ("tendon", "ntendon", 0),
    ("actuator", "nu", 0),
    ("sensor", "nsensor", 0),
]


def test_there_are_rigs():
    assert "leg_extension" in list_models()


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.parent.name)
def test_scene_compiles_with_mujoco_and_dm_control(scene):
    m = mujoco.MjModel.from_xml_path(str(scene))
    physics = mjcf.Physics.from_mjcf_model(mjcf.from_path(str(scene)))
    assert physics.model.nq == m.nq and physics.model.nu == m.nu
    rig = mujoco.MjModel.from_xml_path(str(scene.parent / f"{scene.parent.name}.xml"))
    assert rig.nbody == m.nbody  # the scene adds no bodies, only floor, light and camera


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.parent.name)
def test_every_element_is_named(scene):
    m = mujoco.MjModel.from_xml_path(str(scene))
    for kind, count, first in _NAMED:
        unnamed = [i for i in range(first, getattr(m, count)) if not getattr(m, kind)(i).name]
        assert not unnamed, f"unnamed {kind}s {unnamed} in {scene}"
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.parent.name)
def test_golden_model_sizes(scene):
    assert model_sizes(mujoco.MjModel.from_xml_path(str(scene))) == GOLDEN[scene.parent.name]


@pytest.mark.parametrize("rig", list_models())
def test_random_in_range_stimulation_gives_no_warnings(rig):
    """5 s of random stimulation (a new uniform value in [0, device max] every 50 ms on every
    channel) with each participant of the rig: no MuJoCo warning, nothing non-finite."""
    for name in list_participants(rig):
        participant = load_participant(rig, name)
        muscles = list(participant.muscles)
        rng = np.random.default_rng(0)
        levels = rng.uniform(0.0, 1.0, size=(101, len(muscles)))
        spans = [participant.muscles[mu]["saturation"] * 1.2 for mu in muscles]
        commands = {
            mu: (
                lambda t, i=i, levels=levels, spans=spans: float(
                    levels[int(t / 0.05), i] * spans[i]
                )
            )
            for i, mu in enumerate(muscles)
        }
        stim = Stimulator(
            "amplitude", 35.0, muscles, device_range=(0.0, max(spans)), resolution=0.1
        )
        sim = Simulation(rig, participant, stim, OpenLoop(commands))
        rec = sim.run(5.0)  # raises SimulationDivergedError on warnings or NaN
        assert all(w.number == 0 for w in sim.data.warning)
        assert np.isfinite(np.column_stack(list(rec.columns.values()))).all()


def test_leg_moment_arm_has_human_size_and_shape():
    """Patellar-tendon moment arm 4-6 cm with its peak in mid-range flexion (Krevolin et al. 2004),
    never below 2.5 cm over the joint range, positive (extension) everywhere."""
    m = mujoco.MjModel.from_xml_path(str(models_dir() / "leg_extension" / "scene.xml"))
    d = mujoco.MjData(m)
    qs = np.linspace(m.jnt_range[0, 0], m.jnt_range[0, 1], 200)
    arms = []
    for q in qs:
        d.qpos[0] = q
        mujoco.mj_forward(m, d)
        arms.append(-float(np.atleast_2d(d.ten_J)[0, 0]))
    arms = np.array(arms)
    assert arms.min() > 0.025 and 0.04 < arms.max() < 0.06
    flexion_at_peak = np.degrees(np.pi / 2 - qs[np.argmax(arms)])
    assert 20.0 < flexion_at_peak < 60.0
    assert np.max(np.abs(np.diff(arms))) < 0.002, "moment arm must vary smoothly (no wrap jumps)"
