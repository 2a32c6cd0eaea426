"""``fesmj`` command line: list what exists, run a scenario, sweep a scenario's parameters,
calibrate a participant, report the scenarios' fidelity to the papers."""

from __future__ import annotations

import argparse
import importlib
import logging
import re
import shutil
import sys
import textwrap
from pathlib import Path

from fesmj.cli_checks import Once, check_rerun_path, flag_warnings, stdout_closed, sweep_settings
from fesmj.errors import FesmjError, ParameterError, UnknownNameError
from fesmj.experiment.executors import BACKENDS
from fesmj.experiment.options import RERUN_MODES, RunOptions
from fesmj.experiment.report import writable_folder
from fesmj.experiment.sweep import MAX_JOBS
from fesmj.interrupts import Interrupted, handled
from fesmj.view.viewer import parse_bind, rerun_executable, serve_until_interrupted, web_pages

#: The subcommands that live in modules of their own, each with ``add_parser(subparsers)``
#: (``fesmj view``, ``evaluate``, ``compare``, ``warm``, ``device``).
COMMANDS = (
    "fesmj.view.command",
    "fesmj.experiment.evaluate_command",
    "fesmj.experiment.compare_command",
    "fesmj.experiment.warm",
    "fesmj.device.command",
)


def _registry():
    from fesmj.experiment import registry
    from fesmj.models import list_models

    return registry.table("scenario"), registry.table("controller"), list_models()


def _first_sentence(doc: str | None) -> str:
    """The docstring's first sentence, whole, without RST markup (a paragraph that introduces
    equations with a colon ends there)."""
    paragraph = " ".join((doc or "").strip().split("\n\n")[0].split()).replace("``", "")
    end = re.search(r"(?<!\bal)(?<!e\.g)(?<!i\.e)\.\s+(?=[A-Z(])", paragraph)
    text = paragraph[: end.start() + 1] if end else paragraph
    return text[:-1] + "." if text.endswith(":") else text


def _entry(name: str, text: str, width: int) -> str:
    """``name`` then ``text`` wrapped to the terminal, continuation lines aligned under the text."""
    columns = max(60, shutil.get_terminal_size((100, 20)).columns)
    return textwrap.fill(
        text,
        width=columns,
        initial_indent=f"  {name:{width}s}",
        subsequent_indent=" " * (width + 2),
    )


def cmd_list(_: argparse.Namespace) -> int:
    scenarios, controllers, models = _registry()
    from fesmj.participant import list_participants

    width = max(len(n) for n in [*scenarios, *controllers, *models]) + 2
    print("scenarios:")
    for s in scenarios.values():
        who = f"; participants: {', '.join(s.participants)}" if s.participants else ""
        runs = "all compared" if s.compare else f"default {s.default_controller}"
        print(
            _entry(
                s.name,
                f"{s.summary} [{s.paper}; controllers: {', '.join(s.controllers)} ({runs}){who}]",
                width,
            )
        )
    print("controllers:")
    for name, cls in controllers.items():
        print(_entry(name, _first_sentence(cls.__doc__), width))
    print("models:")
    for m in models:
        print(_entry(m, f"participants: {', '.join(list_participants(m)) or '-'}", width))
    return 0


RERUN_HELP = (
    "spawn | save [PATH.rrd] | web | none (default: spawn with a display, else save into --out)"
)


def split_rerun(argv: list[str]) -> list[str]:
    """``--rerun MODE [PATH.rrd]`` as ``--rerun MODE [--rerun-path PATH.rrd]``: only a path (a
    word with a ``/`` or a ``.``, which scenario names never have) after ``save`` is taken, so the
    option never swallows the scenario's name; it must end in ``.rrd``."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--rerun" or arg.startswith("--rerun="):
            if "=" in arg:
                mode, i = arg.split("=", 1)[1], i + 1
            elif i + 1 < len(argv):
                mode, i = argv[i + 1], i + 2
            else:
                raise ParameterError("--rerun", None, RERUN_HELP)
            if mode not in RERUN_MODES or mode == "auto":
                raise ParameterError("--rerun", mode, RERUN_HELP)
            out += ["--rerun", mode]
            path = (
                argv[i] if mode == "save" and i < len(argv) and not argv[i].startswith("-") else ""
            )
            if path.endswith(".rrd"):
                out += ["--rerun-path", path]
                i += 1
            elif "/" in path or "." in path:  # a path, not a scenario name
                raise ParameterError(
                    "--rerun save", path, "a file path ending in .rrd (or none: save into --out)"
                )
            continue
        out.append(arg)
        i += 1
    return out


def _options(args: argparse.Namespace) -> RunOptions:
    parse_bind(args.bind)  # an address to listen on, checked before anything starts
    rerun = getattr(args, "rerun", None) or "none"
    return RunOptions(
        controller=",".join(args.controller) if args.controller else None,
        name=getattr(args, "name", None),
        duration=args.duration,
        seed=args.seed,
        out=args.out,
        rerun=rerun,
        rerun_path=getattr(args, "rerun_path", None),
        progress=not args.no_progress,
        participants=tuple(args.participant) if args.participant else None,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        csv=args.csv,
        figures=not args.no_figures,
        bind=args.bind,
        loop=getattr(args, "loop", None),
        fail_fast=getattr(args, "fail_fast", False),
    )


def _scenario(name: str):
    scenarios, _, _ = _registry()
    if name not in scenarios:
        raise UnknownNameError("scenario", name, scenarios)
    return scenarios[name]


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _scenario(args.scenario)
    options = _options(args)
    check_rerun_path(options.rerun_path, options.out)
    scenario.controller_names(options)  # fail on a bad controller or participant before any work
    scenario.participant_names(options)
    result = scenario.run(options)
    print(
        f"run: {result.folder}/ (also {options.out / scenario.name / 'latest'}); records: "
        "<trial>/record.parquet (.json; .csv with --csv); metrics.json, tables.txt"
    )
    _print_recordings(result.rrd_paths)
    if options.rerun == "web" and web_pages():  # (a viewer that could not start: saved instead)
        serve_until_interrupted()
    return 0


def _print_recordings(paths) -> None:
    """One line: the recording, or how many there are and where (a line per trial filled the
    console: 60 for leg-fatigue-30s)."""
    paths = list(paths)
    if len(paths) == 1:
        print(f"rerun recording: {paths[0]}  (open it with: {rerun_executable()} {paths[0]})")
    elif paths:
        folders = sorted({str(Path(p).parent) for p in paths})
        print(
            f"rerun recordings: {len(paths)} .rrd files in {', '.join(folders)}  (open one with: "
            f"{rerun_executable()} {paths[0]})"
        )


def cmd_sweep(args: argparse.Namespace) -> int:
    from fesmj.experiment.sweep import print_rows, run_sweep, write_rows

    scenario = _scenario(args.scenario)
    options = _options(args)
    settings = sweep_settings(args.set)
    scenario.participant_names(options)
    rows = run_sweep(
        scenario, options, settings, out=writable_folder(options.out), max_jobs=args.max_jobs
    )
    print_rows(rows, settings)
    for p in write_rows(rows, options.out):
        print(f"sweep table: {p}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit participant values to targets or a record (:func:`fesmj.fit.command.calibrate_command`);
    print the fit and residual tables; write ``OUT/<participant>.toml`` and
    ``OUT/calibration.json``."""
    from fesmj.fit.command import calibrate_command

    return calibrate_command(_scenario(args.scenario), _options(args), args)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="scenario name (fesmj list; fesmj run SCENARIO --help for its options)"
    )
    p.add_argument(
        "--controller",
        action="append",
        metavar="NAME[,NAME...]",
        help="controller name, or several (rise,pd, or the flag repeated): each runs on the same "
        "participants and protocol, reported in one table (default: the scenario's; see fesmj "
        "run SCENARIO --help)",
    )
    p.add_argument(
        "--duration",
        type=float,
        action=Once,
        help="trial duration in seconds (default: the paper's)",
    )
    p.add_argument(
        "--participant",
        action="append",
        metavar="NAME",
        help="run only this participant (repeatable; scenarios with several participants)",
    )
    p.add_argument(
        "--seed",
        action=Once,
        type=int,
        default=0,
        help="seed of the random parts: measurement noise, NN initial weights "
        "(fatigue-compensating controllers) and a muscle's varying response (a participant's "
        "variability table); deterministic scenarios say it changes nothing "
        "(default 0)",
    )
    p.add_argument(
        "--executor",
        action=Once,
        choices=BACKENDS,
        default="process",
        help="run independent trials serially, on local processes or on Ray (default: process)",
    )
    p.add_argument(
        "--workers",
        type=int,
        action=Once,
        help="processes or Ray CPUs (default: the machine's cores)",
    )
    p.add_argument(
        "--address",
        action=Once,
        help="Ray cluster address (ray start --head prints it; default: a local Ray)",
    )
    p.add_argument(
        "--csv",
        action="store_true",
        help="also write each trial's record.csv (the record.parquet values as text, 9 "
        "significant digits; default: Parquet only)",
    )
    p.add_argument("--no-figures", action="store_true", help="do not draw the PNG figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--loop",
        action=Once,
        default=None,
        metavar="LOOP",
        help="step loop: auto (compiled when every part has a kernel), python or compiled "
        "(default: $FESMJ_LOOP or auto)",
    )


def scenario_help(name: str) -> str | None:
    """What ``fesmj run SCENARIO --help`` adds: the scenario's paper, controllers, participants and
    default duration (None for an unknown name)."""
    scenarios, _, _ = _registry()
    if name not in scenarios:
        return None
    sc = scenarios[name]
    runs = (
        "all of them are compared unless --controller picks some"
        if sc.compare
        else f"default {sc.default_controller}"
    ) + ("; several in one table: --controller a,b" if len(sc.controllers) > 1 else "")
    lines = [
        f"scenario {sc.name}: {sc.summary}",
        f"  paper:        {sc.paper}",
        f"  controllers:  {', '.join(sc.controllers)} ({runs})",
    ]
    if sc.participants:
        default = (
            sc.default_participants if sc.default_participants is not None else sc.participants
        )
        lines.append(
            f"  participants: {', '.join(sc.participants)} (default: {', '.join(default)})"
        )
    else:
        lines.append("  participants: one fixed participant")
    duration = (
        f"{sc.default_duration:g} s by default (--duration S)"
        if sc.default_duration
        else "fixed by the protocol"
    )
    lines.append(f"  duration:     {duration}")
    from fesmj.experiment.estimate import help_line

    defaults = RunOptions(progress=False)
    n = sc.trial_count(defaults)
    lines.append(f"  trials:       {n} at the defaults (the progress line counts them)")
    lines.append(f"  time:         {help_line(sc.jobs(defaults))}")
    return "\n".join(lines)


def build_parser(epilog: str | None = None) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="fesmj", description="MuJoCo simulator of FES experiments")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="scenarios, controllers and models").set_defaults(func=cmd_list)
    run = sub.add_parser(
        "run",
        help="run a scenario and print the paper's table",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _common(run)
    run.add_argument(
        "--rerun",
        action=Once,
        default="auto",
        metavar="MODE",
        choices=[m for m in RERUN_MODES if m != "auto"],
        help=RERUN_HELP,
    )
    run.add_argument("--rerun-path", action=Once, help=argparse.SUPPRESS)
    run.add_argument(
        "--bind",
        action=Once,
        default="127.0.0.1",
        metavar="ADDR[:PORT]",
        help="address the Rerun viewer's servers listen on (default 127.0.0.1: this machine only, "
        "on free ports; a PORT named uses that port, and a viewer already listening there)",
    )
    _fail_fast(run)
    run.add_argument(
        "--out",
        action=Once,
        default="out",
        help="output folder: each run writes OUT/SCENARIO/RUN-ID/, OUT/SCENARIO/latest names the "
        "newest (default: out)",
    )
    run.add_argument(
        "--name",
        action=Once,
        help="the run's folder name, OUT/SCENARIO/NAME/ (a run of that name is written over; "
        "default: the UTC time, the controllers and the participants)",
    )
    run.set_defaults(func=cmd_run)
    sweep = sub.add_parser(
        "sweep",
        help="run a scenario's trials over a grid of participants and parameter values",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _common(sweep)
    sweep.add_argument(
        "--set",
        action="append",
        metavar="ADDRESS=V1,V2",
        help="values of a parameter, e.g. rise.ks=10,16.8 "
        "(repeatable: the grid of all combinations)",
    )
    sweep.add_argument(
        "--out",
        action=Once,
        default="out/sweep",
        help="folder for sweep.csv / sweep.parquet (default: out/sweep)",
    )
    sweep.add_argument(
        "--max-jobs",
        type=int,
        default=MAX_JOBS,
        metavar="N",
        help=f"largest sweep accepted, in jobs (default {MAX_JOBS:,}; checked before it starts)",
    )
    _fail_fast(sweep)
    sweep.set_defaults(func=cmd_sweep, bind="127.0.0.1")
    _calibrate_parser(sub, epilog)
    _fidelity_parser(sub)
    _validate_parser(sub)
    for module in COMMANDS:
        importlib.import_module(module).add_parser(sub)
    return ap


def _fail_fast(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first failed trial (the others not run) instead of running the rest; "
        "either way what finished is written and the exit status is 3",
    )


def _validate_parser(sub) -> None:
    """``fesmj validate PARTICIPANT``: :mod:`fesmj.experiment.validate_output`."""
    from fesmj.experiment import validate_output as vo

    v = sub.add_parser(
        "validate", help="measure a participant on its locked rig against the literature"
    )
    vo.add_arguments(v)
    v.set_defaults(func=vo.cmd_validate)


def _calibrate_parser(sub, epilog: str | None) -> None:
    """``fesmj calibrate``'s arguments (:func:`cmd_calibrate`; its own in
    :mod:`fesmj.fit.arguments`)."""
    from fesmj.fit.arguments import add_arguments

    cal = sub.add_parser(
        "calibrate",
        help="fit participant values to a scenario's target metrics or to a recorded trial",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _common(cal)
    add_arguments(cal)
    cal.set_defaults(func=cmd_calibrate, bind="127.0.0.1")


def _fidelity_parser(sub) -> None:
    """``fesmj fidelity``: its arguments and command are :mod:`fesmj.experiment.fidelity_doc`'s."""
    from fesmj import __version__
    from fesmj.experiment.fidelity_doc import add_parser

    add_parser(sub, __version__)


def _epilog(argv: list[str]) -> str | None:
    """The scenario's help when ``argv`` asks for ``run|sweep SCENARIO --help``."""
    if (
        len(argv) < 2
        or argv[0] not in ("run", "sweep", "calibrate")
        or not {"-h", "--help"} & set(argv)
    ):
        return None
    names = [a for a in argv[1:] if not a.startswith("-")]
    return scenario_help(names[0]) if names else None


def main(argv: list[str] | None = None) -> int:
    """Run a command; exit status 0, 2 for a typed fesmj error, 3 when some trials of a run or
    sweep failed (the rest written: :mod:`fesmj.experiment.failures`), 130 / 143 when SIGINT /
    SIGTERM ended the run (what finished is written, :mod:`fesmj.interrupts`), 141 when the reader
    of the output went away (:mod:`fesmj.cli_checks`), without a traceback."""
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        argv = split_rerun(argv)
    except FesmjError as exc:
        print(f"fesmj: error: {exc}", file=sys.stderr)
        return 2
    args = build_parser(_epilog(argv)).parse_args(argv)
    args.argv = argv
    for warning in flag_warnings(args):
        print(f"fesmj: warning: {warning}", file=sys.stderr)
    try:
        with handled():
            code = args.func(args)
            sys.stdout.flush()  # here, where a closed pipe is caught, not at the exit
            return code
    except BrokenPipeError:  # the reader of the output went away (fesmj list | head)
        return stdout_closed()
    except FesmjError as exc:
        print(f"fesmj: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_status", 2)
    except Interrupted as stop:
        return stop.code
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
