"""The ``fesmj evaluate`` command: its arguments (:func:`add_parser`) and :func:`run`.

    fesmj evaluate CONTROLLER --rig leg|arm|tricycle [--param NAME=VALUE ...] [--params FILE]
                   [--name NAME] [--protocol SCENARIO ...] [--quick] [--out DIR]
                   [--executor serial|process|ray] [--workers N] [--address ADDR] [--seed N]
    fesmj evaluate --builtin --rig leg [--rig arm ...] --out docs/benchmark

``CONTROLLER`` is ``package.module:Class`` or ``path/to/file.py:Class``
(:mod:`fesmj.experiment.evaluate_load`); ``--builtin`` evaluates the papers' controllers alone,
the benchmark's reference table. The logic is :mod:`fesmj.experiment.evaluate`, the report
:mod:`fesmj.experiment.evaluate_report`.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from fesmj.errors import ParameterError
from fesmj.experiment.evaluate_protocols import RIGS, protocols
from fesmj.experiment.executors import BACKENDS

DEFAULT_OUT = Path("out/evaluate")


def add_parser(sub) -> None:
    """Add ``evaluate`` to the ``fesmj`` subcommands ``sub``."""
    ev = sub.add_parser(
        "evaluate",
        help="score a controller on a rig's paper protocols and rank it against the papers' ones",
        description=(
            "Run CONTROLLER on every protocol of the rig's papers that can run it and on every "
            "participant of the cohorts, score it with the papers' metrics and rank it against "
            "the built-in controllers: OUT/evaluate.md, OUT/evaluate.json, OUT/figures/*.png, "
            "records under OUT/runs/ (--records)."
        ),
    )
    ev.add_argument(
        "controller",
        nargs="?",
        metavar="CONTROLLER",
        help="package.module:Class or path/to/file.py:Class (a fesmj.Controller subclass)",
    )
    ev.add_argument(
        "--rig",
        action="append",
        choices=sorted(RIGS),
        required=True,
        help="the rig whose protocols run (one with CONTROLLER; repeatable with --builtin)",
    )
    ev.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a constructor argument of CONTROLLER (a JSON value or a string; repeatable)",
    )
    ev.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="FILE",
        help="constructor arguments from a TOML or JSON table (--param wins)",
    )
    ev.add_argument("--name", help="the name to register CONTROLLER as (default: its own name)")
    ev.add_argument(
        "--builtin", action="store_true", help="only the built-in controllers (the reference table)"
    )
    ev.add_argument(
        "--protocol",
        action="append",
        default=[],
        metavar="SCENARIO",
        help="only this protocol of the rig (repeatable; default: all of them)",
    )
    ev.add_argument(
        "--quick",
        action="store_true",
        help="one participant per protocol, short trials (not comparable to the papers)",
    )
    ev.add_argument(
        "--out", default=str(DEFAULT_OUT), help=f"report folder (default {DEFAULT_OUT})"
    )
    ev.add_argument(
        "--records",
        metavar="DIR",
        help="folder of the runs' records, one subfolder per controller (default: OUT/runs)",
    )
    ev.add_argument("--executor", choices=BACKENDS, default="process", help="as for fesmj run")
    ev.add_argument("--workers", type=int, help="workers (default: the machine's cores)")
    ev.add_argument("--address", help="Ray cluster address (with --executor ray)")
    ev.add_argument("--seed", type=int, default=0, help="seed of every run (default 0)")
    ev.add_argument(
        "--loop", choices=("auto", "python", "compiled"), help="step loop (default: auto)"
    )
    ev.add_argument("--no-figures", action="store_true", help="skip the PNG charts")
    ev.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if args.builtin and args.controller:
        raise ParameterError("CONTROLLER", args.controller, "none with --builtin")
    if not args.builtin and not args.controller:
        raise ParameterError(
            "CONTROLLER", None, "package.module:Class or path/to/file.py:Class (or --builtin)"
        )
    if args.controller and len(set(args.rig)) != 1:
        raise ParameterError("--rig", args.rig, "one rig for a controller (it drives one rig)")
    if args.builtin and (args.param or args.params or args.name):
        raise ParameterError("--param", args.param, "none with --builtin")
    if args.workers is not None and args.workers < 1:
        raise ParameterError("--workers", args.workers, "an integer >= 1")
    if args.seed < 0:
        raise ParameterError("--seed", args.seed, "an integer >= 0")


def _version() -> str:
    """fesmj's installed version (the distribution's metadata)."""
    from importlib import metadata

    try:
        return metadata.version("fesmj")
    except metadata.PackageNotFoundError:
        return "unknown"


def run(args: argparse.Namespace) -> int:
    """``fesmj evaluate``: check the arguments and the controller before anything runs, run the
    protocols, write the report; exit status 0 (2 for a bad input, raised as a typed error)."""
    from fesmj.experiment.evaluate import Settings, run_evaluation
    from fesmj.experiment.evaluate_load import (
        check_executor,
        check_rig,
        load_controller,
        parse_params,
    )
    from fesmj.experiment.evaluate_report import write_report

    _check(args)
    rigs = tuple(dict.fromkeys(args.rig))
    chosen = [p for rig in rigs for p in protocols(rig, tuple(args.protocol))]
    if not chosen:
        raise ParameterError("--protocol", args.protocol, "a protocol of the rigs chosen")
    user = None
    if args.controller:
        user = load_controller(
            args.controller, parse_params(args.param, args.params), args.name or None
        )
        builtin = sorted({c for p in chosen for c in (*p.builtins, *p.slots)})
        if user.name in builtin:
            raise ParameterError(
                "CONTROLLER",
                args.controller,
                f"a controller other than the protocols' own ({', '.join(builtin)}: they run "
                "beside it, --builtin alone), or another --name",
            )
        rig = RIGS[rigs[0]]
        check_rig(user, rig.name, rig.reference, rig.setup, rig.outputs, rig.units, rig.signals)
        check_executor(user, args.executor)
    out = Path(args.out)
    if out.is_file():
        raise ParameterError("--out", str(out), "a folder (not a file)")
    records = Path(args.records) if args.records else out / "runs"
    settings = Settings(
        records, args.executor, args.workers, args.address, args.quick, args.seed, args.loop
    )
    argv = getattr(args, "argv", None)
    command = "fesmj " + (shlex.join(argv) if argv else "evaluate")
    evaluation = run_evaluation(chosen, rigs, user, settings, command, _version())
    written = write_report(evaluation, out, figures=not args.no_figures)
    others = ", ".join(map(str, written[1:3]))
    print(f"evaluate: {written[0]} ({evaluation.seconds:.0f} s); also {others}")
    for result in evaluation.results:
        top = ", ".join(
            f"{i}. {e.label}{' (yours)' if e.user else ''}" for i, e in enumerate(result.entries, 1)
        )
        print(f"  {result.protocol.scenario} by {result.protocol.primary.label}: {top}")
    sys.stdout.flush()
    return 0
