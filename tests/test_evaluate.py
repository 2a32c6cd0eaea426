"""``fesmj evaluate``: a controller from a file ranked beside the papers' controllers, the report's
three files, strict JSON, and typed errors for bad input (exit 2, nothing run)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fesmj.cli import main
from fesmj.errors import ParameterError
from fesmj.experiment.evaluate import Entry, rank_key
from fesmj.experiment.evaluate_load import load_controller, parse_params
from fesmj.experiment.evaluate_protocols import RIGS, every_protocol, protocols

ROOT = Path(__file__).resolve().parents[1]
BANG_BANG = f"{ROOT / 'examples/controllers/bang_bang.py'}:BangBang"
ARM_PD = f"{ROOT / 'examples/controllers/arm_pd.py'}:ArmPD"


def _strict(text: str):
    def refuse(constant: str):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_file_controller_on_the_leg_is_ranked_beside_rise_and_pd(tmp_path, capsys):
    """The README's BangBang from a file, --quick, serially, on leg-tracking: ranked with RISE and
    PD by RMS error, evaluate.md / evaluate.json / the chart written, the JSON strict."""
    out = tmp_path / "ev"
    argv = ["evaluate", BANG_BANG, "--rig", "leg", "--quick", "--executor", "serial"]
    argv += ["--protocol", "leg-tracking", "--name", "test-bang-bang", "--param", "on=60"]
    assert main([*argv, "--out", str(out)]) == 0
    report = _strict((out / "evaluate.json").read_text())
    ranking = report["protocols"]["leg-tracking"]["ranking"]
    assert sorted(ranking) == ["pd", "rise", "test-bang-bang"]
    rows = report["summary"]
    rms = {c: rows[f"leg-tracking/{c}"]["rms_error_deg"] for c in ranking}
    assert all(math.isfinite(v) for v in rms.values())
    assert [rms[c] for c in ranking] == sorted(rms.values())  # ranked by the primary metric
    assert [rows[f"leg-tracking/{c}"]["rank"] for c in ranking] == [1, 2, 3]
    assert report["quick"] is True and report["comparable_to_papers"] is False
    assert report["controller"]["params"] == {"on": 60}
    text = (out / "evaluate.md").read_text()
    assert "not comparable to the papers" in text
    assert "**test-bang-bang (yours)**" in text and "(paper 2.75)" in text
    assert (out / "figures" / "leg-tracking.png").stat().st_size > 1000
    assert (out / "runs" / "test-bang-bang" / "leg-tracking").is_dir()
    assert "leg-tracking by RMS error (deg)" in capsys.readouterr().out


def test_process_workers_build_a_controller_registered_at_run_time(tmp_path):
    """The process pool forks after the registration, so its workers build the user's class."""
    out = tmp_path / "ev"
    argv = ["evaluate", ARM_PD, "--rig", "arm", "--quick", "--protocol", "arm-tracking"]
    argv += ["--executor", "process", "--workers", "2", "--out", str(out), "--no-figures"]
    assert main(argv) == 0
    report = _strict((out / "evaluate.json").read_text())
    assert set(report["protocols"]["arm-tracking"]["ranking"]) == {"pd-dc", "pd-a", "arm-pd"}
    assert math.isfinite(report["summary"]["arm-tracking/arm-pd"]["rms_error_deg"])


@pytest.mark.parametrize(
    "argv, names",
    [
        (["no_such_module_xyz:Thing", "--rig", "leg"], "an importable module"),
        ([f"{ROOT / 'examples/controllers/bang_bang.py'}:Nope", "--rig", "leg"], "BangBang"),
        (["fesmj.parts.trajectories:Sinusoid", "--rig", "leg"], "subclass of fesmj.Controller"),
        ([BANG_BANG, "--rig", "arm"], "outputs of the arm: biceps, triceps"),
        ([BANG_BANG, "--rig", "leg", "--param", "gain=3"], "the law's parameters ('on',)"),
        ([BANG_BANG, "--rig", "leg", "--executor", "ray"], "serial or process"),
        ([BANG_BANG, "--rig", "leg", "--rig", "arm"], "one rig for a controller"),
        ([BANG_BANG, "--rig", "leg", "--protocol", "arm-tracking"], "leg-tracking"),
        (["--rig", "leg"], "or --builtin"),
    ],
)
def test_bad_input_is_a_typed_error_naming_what_is_allowed(argv, names, tmp_path, capsys):
    assert main(["evaluate", *argv, "--out", str(tmp_path / "ev")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fesmj: error:") and names in err and "Traceback" not in err
    assert not (tmp_path / "ev").exists()  # nothing ran


def test_parameters_from_pairs_and_files(tmp_path):
    (tmp_path / "p.toml").write_text("on = 55.0\nlabel = 'x'\n")
    (tmp_path / "p.json").write_text('{"on": 50}')
    assert parse_params(["on=65", "mode=fast"], [str(tmp_path / "p.toml")]) == {
        "on": 65,
        "label": "x",
        "mode": "fast",
    }
    assert parse_params([], [str(tmp_path / "p.json")]) == {"on": 50}
    with pytest.raises(ParameterError, match="--param"):
        parse_params(["on"])
    with pytest.raises(ParameterError, match="--params"):
        parse_params([], [str(tmp_path / "missing.toml")])


def test_loading_a_file_twice_gives_the_same_registered_class():
    first = load_controller(BANG_BANG, name="test-bang-bang-twice")
    again = load_controller(BANG_BANG, name="test-bang-bang-twice")
    assert first.cls is again.cls and first.name == "test-bang-bang-twice"


def test_missing_values_rank_last_and_every_rig_has_protocols():
    leg = protocols("leg")[0]
    entries = [
        Entry("a", "a", False, {leg.primary.key: math.nan}),
        Entry("b", "b", False, {leg.primary.key: 3.0}),
        Entry("c", "c", True, {leg.primary.key: 1.0}),
    ]
    assert [e.label for e in sorted(entries, key=rank_key(leg))] == ["c", "b", "a"]
    everything = every_protocol()
    assert {p.rig for p in everything} == {"leg", "arm", "tricycle"}
    for rig in RIGS:  # the rig's order lists its papers' protocols, each declared by its scenario
        assert [p.scenario for p in protocols(rig)] == list(RIGS[rig].order)
    for p in everything:  # the paper's values name metrics of the protocol
        keys = {m.key for m in p.metrics}
        assert all(set(values) <= keys for values in p.paper.values()), p.scenario
        assert set(p.paper) <= set(p.builtins), p.scenario


def test_a_module_reference_is_imported_and_a_builtin_is_refused(tmp_path, monkeypatch, capsys):
    source = (ROOT / "examples/controllers/bang_bang.py").read_text()
    (tmp_path / "my_controllers.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    user = load_controller("my_controllers:BangBang", {"on": 50.0}, name="test-module-bang-bang")
    assert user.cls.__module__ == "my_controllers" and user.params == {"on": 50.0}
    with pytest.raises(ParameterError, match="BangBang"):
        load_controller("my_controllers:Missing")
    out = tmp_path / "ev"
    assert main(["evaluate", "fesmj.controllers.pd:PD", "--rig", "leg", "--out", str(out)]) == 2
    assert "other than the protocols' own" in capsys.readouterr().err


def test_the_example_bang_bang_is_the_readme_s():
    """examples/controllers/bang_bang.py holds the README's BangBang (its control law and its
    class), unchanged."""
    import re

    def bang_bang(text: str) -> str:
        found = re.search(
            r"^@fesmj\.control_law\((?:.*\n)*?"
            r"class BangBang\(fesmj\.LawController\):\n(?:    .*\n)+",
            text,
            flags=re.M,
        )
        assert found, "no BangBang law and class"
        return found.group(0).rstrip()

    readme = (ROOT / "README.md").read_text()
    example = (ROOT / "examples/controllers/bang_bang.py").read_text()
    assert bang_bang(example) == bang_bang(readme)
