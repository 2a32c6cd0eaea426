"""The split-crank tricycle's ``home`` keyframe: the rider's legs solved on their pedals.

    python -m fesmj.scenarios.tricycle.keyframe [rig] [--crank-left DEG] [--write]

solves the closed chains (:func:`fesmj.rig.closed_chain.home_keyframe`) with the left crank at
``--crank-left`` degrees and the right one pi further, and prints the keyframe line (``--write``:
replaces it in the rig's MJCF).
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import mujoco

from fesmj.errors import ModelFileError
from fesmj.rig.closed_chain import home_keyframe


def main(argv: list[str] | None = None) -> None:
    """Print (``--write``: write into the MJCF) the rig's ``home`` keyframe: its chains solved with
    the left crank at ``--crank-left`` degrees and the right one pi further."""
    from fesmj.models import models_dir

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("rig", nargs="?", default="split_crank_tricycle")
    ap.add_argument(
        "--crank-left", type=float, default=0.0, help="left crank angle, deg (default 0: up)"
    )
    ap.add_argument(
        "--write", action="store_true", help="replace the home keyframe's qpos in <rig>.xml"
    )
    args = ap.parse_args(argv)
    path = models_dir() / args.rig / f"{args.rig}.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    left = math.radians(args.crank_left)
    qpos = home_keyframe(model, {"crank_left": left, "crank_right": left + math.pi})
    text = " ".join(f"{v:.9f}" for v in qpos)
    print(f'<key name="home" qpos="{text}"/>')
    if args.write:
        xml = path.read_text()
        new, count = re.subn(
            r'<key name="home" qpos="[^"]*"/>', f'<key name="home" qpos="{text}"/>', xml
        )
        if count != 1:
            raise ModelFileError(f'{path}: expected one <key name="home" qpos="..."/> line')
        Path(path).write_text(new)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
