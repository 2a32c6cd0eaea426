"""Regenerate the golden values the regression tests compare against.

    python tests/golden/regenerate.py            # all golden files
    python tests/golden/regenerate.py --check    # print the differences, write nothing

Writes ``tests/golden/scenarios.json`` (the metrics of every scenario with every controller, from
running the full protocols exactly as ``fesmj run`` does) and ``tests/golden/models.json`` (model
sizes). Only regenerate after a change that is meant to move them, and say in the commit why.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import mujoco

HERE = Path(__file__).resolve().parent
COMMAND = "python tests/golden/regenerate.py"
#: Tolerances of the scenario regression values, per metric. The runs are deterministic: every
#: record is bit-identical on one machine (CI runs on a machine of the same kind as the one that
#: wrote these values), so the default is about 1e-9 relative (the JSON floats round-trip exactly;
#: the margin only absorbs the last bits of sums reordered by a library). A metric gets a looser
#: tolerance only with its reason written beside it. ``metrics`` maps a metric name to
#: ``{"rel", "abs", "why"}``.
TOLERANCE = {
    "default": {"rel": 1e-9, "abs": 1e-12},
    "metrics": {},
}


def _clean(v):
    """Floats at full precision (they round-trip through JSON exactly); NaN (a metric that does not
    exist in this run, e.g. no load change) as null."""
    if isinstance(v, float):
        return None if math.isnan(v) else v
    return v


def scenario_values() -> dict:
    from fesmj.experiment import registry
    from fesmj.experiment.scenario import RunOptions

    values = {}
    with tempfile.TemporaryDirectory() as out:
        for name, scenario in registry.table("scenario").items():
            values[name] = {}
            for case, fields in scenario.regression_cases():
                options = RunOptions(out=Path(out), rerun="none", progress=False, **fields)
                result = scenario.run(options)
                values[name][case] = {
                    trial: {k: _clean(v) for k, v in m.items()}
                    for trial, m in result.metrics.items()
                }
    return values


def model_sizes(m: mujoco.MjModel) -> dict[str, int]:
    """The sizes a golden model file pins (a changed model must be a deliberate change)."""
    return {
        k: int(getattr(m, k))
        for k in (
            "nq",
            "nv",
            "nu",
            "na",
            "nbody",
            "njnt",
            "ngeom",
            "nsite",
            "ntendon",
            "nsensor",
            "nkey",
        )
    }


def all_model_sizes() -> dict:
    from fesmj.models import models_dir

    return {
        p.parent.name: model_sizes(mujoco.MjModel.from_xml_path(str(p)))
        for p in sorted(models_dir().glob("*/scene.xml"))
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    files = {
        "models.json": all_model_sizes(),
        "scenarios.json": {"command": COMMAND, "tolerance": TOLERANCE, "values": scenario_values()},
    }
    for name, content in files.items():
        text = json.dumps(content, indent=2, sort_keys=True) + "\n"
        path = HERE / name
        if args.check:
            old = path.read_text() if path.exists() else ""
            print(f"{name}: {'unchanged' if old == text else 'CHANGED'}")
        else:
            path.write_text(text)
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
