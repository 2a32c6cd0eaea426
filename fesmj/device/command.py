"""``fesmj device serve``: a virtual RehaStim 2 on a pseudo-terminal stimulating a virtual
participant in real time (:mod:`fesmj.device.participant_link`), until Ctrl-C / SIGTERM or
``--duration``; then the record is saved like a ``fesmj run`` trial's (``--out``/device-<rig>-
<participant>/record.*) and the Rerun view (``--rerun``) closed."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fesmj.errors import ParameterError
from fesmj.interrupts import deferred

RERUN_CHOICES = ("none", "save", "spawn", "web")
SWITCH_INTERVAL = 0.0005  # s: sys.setswitchinterval in the serving process


def add_parser(sub) -> None:
    """Add ``device serve`` to the ``fesmj`` subcommands ``sub``."""
    device = sub.add_parser("device", help="a virtual RehaStim 2 for a lab's pysciencemode script")
    actions = device.add_subparsers(dest="action", required=True)
    serve = actions.add_parser(
        "serve",
        help="serve a virtual RehaStim 2 on a pseudo-terminal until Ctrl-C",
        description="Prints the serial port to give pysciencemode.Rehastim2(port) and the "
        "loopback port of the simulated sensors; see docs/device.md.",
    )
    serve.add_argument("--rig", default="leg_extension", help="rig (default: leg_extension)")
    serve.add_argument("--participant", default="subject1-rl", help="participant of the rig")
    serve.add_argument(
        "--frequency",
        type=float,
        default=1000.0 / 33.0,
        help="pulse rate (Hz) the script's init_channel must ask for (main interval 1000/f ms; "
        "default 1000/33: stimulation_interval=33)",
    )
    serve.add_argument(
        "--sensor-port", type=int, default=0, help="TCP port on 127.0.0.1 (default: a free one)"
    )
    serve.add_argument("--duration", type=float, help="stop after this many seconds")
    serve.add_argument("--out", default="out", help="output folder (default: out)")
    serve.add_argument("--rerun", default="none", choices=RERUN_CHOICES, help="Rerun view")
    serve.add_argument("--rerun-path", help=argparse.SUPPRESS)
    serve.add_argument("--bind", default="127.0.0.1", help="address of a web viewer's servers")
    serve.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted; save the record (also when interrupted)."""
    from fesmj.device.participant_link import VirtualParticipant

    if args.duration is not None and not args.duration > 0:
        raise ParameterError("--duration", args.duration, "seconds > 0")
    folder = Path(args.out) / f"device-{args.rig}-{args.participant}"
    sinks = []
    if args.rerun != "none":
        from fesmj.view.rerun_sink import RerunSink

        path = Path(args.rerun_path) if args.rerun_path else folder / "device.rrd"
        sinks.append(
            RerunSink(
                args.rerun,
                path if args.rerun == "save" else None,
                app_id="fesmj-device",
                title=args.rig.replace("_", " "),
                fallback=path,
                bind=args.bind,
            )
        )
    # the device thread answers while the simulation thread steps: let them alternate every
    # 0.5 ms instead of Python's default 5 ms (the acknowledgement's latency)
    sys.setswitchinterval(SWITCH_INTERVAL)
    vp = VirtualParticipant(
        args.rig, args.participant, args.frequency, sensor_port=args.sensor_port, sinks=sinks
    )
    print(f"serial port: {vp.port}", flush=True)
    print(f"sensors: 127.0.0.1:{vp.sensor_port} ({' '.join(vp.sensor_names)})", flush=True)
    print(f"main interval: {1000.0 / args.frequency:g} ms; Ctrl-C to stop", flush=True)
    vp.start()
    try:
        end = None if args.duration is None else time.monotonic() + args.duration
        while (end is None or time.monotonic() < end) and vp.error is None:
            time.sleep(0.05)
    finally:
        with deferred():
            record = vp.stop()
            paths = record.save(folder)
            print(f"record: {paths['parquet']}", flush=True)
            for sink in sinks:
                if getattr(sink, "saved", None):
                    print(f"rerun recording: {sink.saved}", flush=True)
    if vp.error is not None:
        print(f"fesmj: error: the virtual participant stopped: {vp.error}", file=sys.stderr)
        return 2
    return 0
