"""Where a scenario's runs live, and how anything that reads runs finds them.

Each run of a scenario writes a folder of its own, ``OUT/<scenario>/<run-id>/`` (its trials'
folders, ``metrics.json``, ``tables.txt``, ``comparison.png``, the ``.rrd`` recordings), so two runs
into one ``--out`` never overwrite each other. The id is the user's ``--name`` or, by default, the
UTC time the run started, the controllers and the participants (:func:`run_id`, e.g.
``20261224T095211Z-rise+pd-subject3-rl``). ``OUT/<scenario>/latest`` names the newest run
(:func:`~fesmj.engine.output_files.point_latest`). Readers take a run folder, a scenario folder
(its ``latest``) or a folder of the layout before run folders (``OUT/<scenario>/metrics.json``
directly): :func:`resolve_run`, :func:`runs_in`, :func:`load_run`.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fesmj.engine.output_files import LATEST, real_folder, write_error
from fesmj.errors import ParameterError, RunNotFoundError

METRICS = "metrics.json"
#: what a ``--name`` may be: a folder name of letters, digits and ``. _ + -``, not hidden
NAME_PATTERN = re.compile(r"[A-Za-z0-9_+\-][A-Za-z0-9_.+\-]{0,99}")
NAME_ALLOWED = "1-100 letters, digits, '.', '_', '+', '-' (not starting with '.'; not 'latest')"
ID_PART_MAX = 40  #: characters of the controllers' or participants' part of a default id


def check_name(name: str | None) -> str | None:
    """``name`` if it can be a run's folder name (:data:`NAME_PATTERN`, not ``latest``), else a
    :class:`~fesmj.errors.ParameterError` on ``name``."""
    if name is None:
        return None
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or name == LATEST:
        raise ParameterError("name", name, NAME_ALLOWED)
    return name


def _short(names: Sequence[str], what: str) -> str:
    """Names joined with ``+``, or ``<n>-<what>`` when that is longer than :data:`ID_PART_MAX`."""
    joined = "+".join(names)
    return joined if len(joined) <= ID_PART_MAX else f"{len(names)}-{what}"


def run_id(
    controllers: Sequence[str], participants: Sequence[str], when: float | None = None
) -> str:
    """A readable id for a run started at ``when`` (seconds since the epoch; now by default):
    ``<UTC yyyymmddThhmmssZ>-<controllers>-<participants>`` (each list joined with ``+``, or
    counted when long: ``6-participants``)."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(time.time() if when is None else when))
    parts = [stamp, _short(controllers, "controllers")]
    if participants:
        parts.append(_short(participants, "participants"))
    return "-".join(p for p in parts if p)


def new_run_folder(scenario_folder: Path, name: str | None, default: str) -> Path:
    """The folder of a new run in ``scenario_folder``: ``name`` (the user's ``--name``, used as it
    is: a run of the same name is written over, its lock keeps two at once apart), else ``default``
    made unique with ``-2``, ``-3``, ... (created here, exclusively: two runs starting in the same
    second get folders of their own)."""
    real_folder(scenario_folder)
    if name is not None:
        return real_folder(scenario_folder / check_name(name))  # type: ignore[operator]
    for n in range(1, 1000):
        folder = scenario_folder / (default if n == 1 else f"{default}-{n}")
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise write_error(exc, folder) from None
        return folder
    raise RunNotFoundError(scenario_folder, f"no free run folder name for {default}")


def _latest(folder: Path) -> Path | None:
    """The run ``folder/latest`` names (a link or a text file holding the run's name), or None."""
    link = folder / LATEST
    if link.is_symlink() or link.is_dir():
        return link.resolve()
    if link.is_file():
        return folder / link.read_text().strip()
    return None


def resolve_run(path: Path) -> Path:
    """The run folder ``path`` stands for: ``path`` itself when it holds ``metrics.json`` (a run
    folder, or a scenario folder of the layout before run folders) and has no ``latest``; the run
    its ``latest`` names (a scenario folder); the folder of a ``metrics.json`` given as a file. Else
    a :class:`~fesmj.errors.RunNotFoundError` naming the path."""
    path = Path(path)
    if path.is_file() and path.name == METRICS:
        return path.parent
    if not path.is_dir():
        raise RunNotFoundError(path, "no such folder")
    latest = _latest(path)
    if latest is not None:
        if not (latest / METRICS).is_file():
            raise RunNotFoundError(path, f"its '{LATEST}' names {latest}, which has no {METRICS}")
        return latest
    if (path / METRICS).is_file():
        return path
    raise RunNotFoundError(
        path,
        f"no {METRICS} and no '{LATEST}': give a run folder (OUT/<scenario>/<run>) or "
        "OUT/<scenario>",
    )


def runs_in(path: Path) -> list[Path]:
    """Every run ``path`` holds: a scenario folder's run folders (sorted by name, so default ids
    run oldest first), after its own ``metrics.json`` of the layout before run folders if it has
    one; else the one run ``path`` stands for (:func:`resolve_run`). A trial's folder never holds
    a ``metrics.json``, so a run folder's trials are not taken for runs."""
    path = Path(path)
    if path.is_dir():
        inner = sorted(
            p
            for p in path.iterdir()
            if p.is_dir() and not p.is_symlink() and (p / METRICS).is_file()
        )
        if inner:
            return ([path] if (path / METRICS).is_file() else []) + inner
    return [resolve_run(path)]


@dataclass
class Run:
    """A finished run read back: its ``folder``, ``scenario``, ``summary`` (row -> metric ->
    number), every trial's ``trials`` metrics, and the rest of its ``metrics.json`` (``info``:
    ``partial``, ``run`` with the controllers, participants, duration and seed when recorded)."""

    folder: Path
    scenario: str
    summary: dict[str, dict[str, Any]]
    trials: dict[str, dict[str, Any]]
    info: dict[str, Any]

    @property
    def name(self) -> str:
        """The run's id (its folder's name)."""
        return self.folder.name


def load_run(path: Path) -> Run:
    """The run at ``path`` (:func:`resolve_run`), its ``metrics.json`` read; a
    :class:`~fesmj.errors.RunNotFoundError` if that file is not a scenario's strict JSON."""
    folder = resolve_run(path)
    try:
        content = json.loads((folder / METRICS).read_text())
    except (OSError, ValueError) as exc:
        raise RunNotFoundError(folder, f"{METRICS} cannot be read ({exc})") from None
    if not isinstance(content, dict) or "scenario" not in content or "summary" not in content:
        raise RunNotFoundError(folder, f"{METRICS} has no 'scenario' and 'summary'")
    rest = {k: v for k, v in content.items() if k not in ("summary", "trials")}
    return Run(
        folder, str(content["scenario"]), content["summary"], content.get("trials", {}), rest
    )
