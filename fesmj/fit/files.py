"""Calibration outputs (:mod:`fesmj.fit.calibrate`): the printed fit and residual tables,
``calibration.json``, and the calibrated participant file with its ``[provenance]`` table
(:func:`write_participant`; the format is described in :mod:`fesmj.participant`)."""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fesmj.engine.record import strict_json, write_atomic
from fesmj.errors import CalibrationError, ParameterError
from fesmj.experiment.report import print_table
from fesmj.fit.problems import is_number
from fesmj.participant import PROVENANCE_KINDS, load_participant

if TYPE_CHECKING:
    from fesmj.fit.result import CalibrationResult


def print_result(result: CalibrationResult) -> list[str]:
    """Print the fit table (parameter, start, fitted, SE, bound hit) and the residual table."""
    rows = [
        (
            p.address.partition(".")[2],
            f"{p.lower:.6g}:{p.upper:.6g}",
            f"{s:.6g}",
            f"{v:.6g}",
            f"{se:.3g}" if se is not None else "-",
            b or "no",
        )
        for p, s, v, se, b in zip(
            result.parameters, result.start, result.values, result.se, result.bound_hit, strict=True
        )
    ]
    tables = [
        print_table(
            f"\ncalibration ({result.method}): cost {result.start_cost:.6g} -> {result.cost:.6g} "
            f"over {result.m} residuals, {result.evaluations} points, {result.trials} trials; "
            f"uncertainty: {result.uncertainty}",
            ("parameter", "bounds", "start", "fitted", "SE", "bound hit"),
            rows,
        )
    ]
    if result.residuals and "samples" in result.residuals[0]:
        tables.append(
            print_table(
                "\nresiduals (simulated - recorded)",
                ("signal", "samples", "RMS", "max |error|", "mean", "unit"),
                [
                    (
                        r["target"],
                        r["samples"],
                        f"{r['rms_error']:.4g}",
                        f"{r['max_abs_error']:.4g}",
                        f"{r['mean_error']:.3g}",
                        r["unit"],
                    )
                    for r in result.residuals
                ],
            )
        )
    else:
        tables.append(
            print_table(
                "\nresiduals (simulated - target)",
                ("target", "simulated", "target", "residual", "unit"),
                [
                    (
                        r["target"],
                        f"{r['simulated']:.6g}",
                        f"{r['target_value']:.6g}",
                        f"{r['residual']:+.4g}",
                        r["unit"],
                    )
                    for r in result.residuals
                ],
            )
        )
    if result.correlation is not None and len(result.parameters) > 1:
        names = [p.address.rsplit(".", 1)[-1] for p in result.parameters]
        tables.append(
            print_table(
                "\ncorrelations of the fitted parameters",
                ("", *names),
                [
                    (n, *[f"{c:+.3f}" if c is not None else "-" for c in row])
                    for n, row in zip(names, result.correlation, strict=True)
                ],
            )
        )
    for w in result.warnings:
        print(f"warning: {w}")
    return tables


def write_calibration(result: CalibrationResult, path: str | Path) -> Path:
    path = Path(path)
    write_atomic(path, strict_json(result.to_dict()))
    return path


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r'^(\s*)([A-Za-z0-9_\-]+|"[^"]*")\s*=\s*(.*)$')


def _split_comment(text: str) -> tuple[str, str]:
    """(value, comment) of a TOML line's right-hand side (a ``#`` outside strings starts the
    comment)."""
    quote = None
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 1
            elif c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#":
            return text[:i].rstrip(), text[i + 1 :].strip()
        i += 1
    return text.rstrip(), ""


def value_comments(text: str) -> dict[str, str]:
    """Dotted path -> the comment on its line, for the values of a participant file's tables
    (an inline table's values share their line's comment)."""
    out: dict[str, str] = {}
    table: str | None = ""
    lines = text.splitlines()
    i, last = 0, None
    while i < len(lines):
        line = lines[i]
        i += 1
        if (
            line[:1].isspace() and line.lstrip().startswith("#") and last is not None
        ):  # a comment continued
            for path in last:
                out[path] = f"{out[path]} {line.strip().lstrip('#').strip()}".strip()
            continue
        last = None
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        h = _HEADER.match(line)
        if h and not _KEY.match(line):
            table = None if h.group(1) == "[[" else h.group(2).replace('"', "")
            continue
        k = _KEY.match(line)
        if not k or table is None:
            continue
        value, comment = _split_comment(k.group(3))
        if (
            value.startswith('"""') and value.count('"""') == 1
        ):  # a multi-line string: skip to its end
            while i < len(lines) and '"""' not in lines[i]:
                i += 1
            i += 1
            continue
        path = ".".join(p for p in (table, k.group(2).strip('"')) if p)
        last = [path] + [
            f"{path}.{sub}"
            for sub in re.findall(r"([A-Za-z0-9_\-]+)\s*=", value[1:])
            if value.startswith("{")
        ]
        for leaf in last:
            out[leaf] = comment
    return out


def _leaves(data: Any, prefix: str = "") -> list[str]:
    if isinstance(data, Mapping):
        return [
            p for k, v in data.items() for p in _leaves(v, f"{prefix}.{k}" if prefix else str(k))
        ]
    return [prefix] if is_number(data) else []


def derived_provenance(text: str, data: Mapping[str, Any], file: str) -> dict[str, dict[str, Any]]:
    """Provenance of every number under ``muscles`` and ``joints``: the file's ``[provenance]``
    entry if it has one, else read from the comment on the value (with its continuation lines):
    ``unstated`` without a comment or for a PLACEHOLDER, ``calibrated`` when it says so, ``paper``
    when it cites a table or a figure, ``literature`` otherwise. A heuristic: the source text says
    it was read from the comment, and a file's own ``[provenance]`` entries always win."""
    given = dict(data.get("provenance", {}))
    comments = value_comments(text)
    out = {}
    for path in _leaves({"muscles": data.get("muscles", {}), "joints": data.get("joints", {})}):
        if path in given:
            out[path] = dict(given[path])
            continue
        comment = comments.get(path, "")
        if not comment or re.search(r"PLACEHOLDER|\bTODO\b", comment):
            out[path] = {
                "kind": "unstated",
                "source": f"no source stated for this value in {file}"
                + (f" (its comment: {comment})" if comment else ""),
            }
        elif re.search(r"\bcalibrated\b", comment, re.I):
            out[path] = {
                "kind": "calibrated",
                "source": f"read from the comment in {file}: {comment}",
            }
        elif re.search(r"\bTable\b|\bFig\.?\s|\bTab\.", comment):
            out[path] = {"kind": "paper", "source": f"read from the comment in {file}: {comment}"}
        else:
            out[path] = {
                "kind": "literature",
                "source": f"read from the comment in {file}: {comment}",
            }
    for path, entry in given.items():  # entries on other values (e.g. [paper] tables) are kept
        out.setdefault(path, dict(entry))
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if is_number(v):
        f = float(v)
        return repr(float(f"{f:.8g}"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ParameterError("provenance value", v, "numbers, texts, lists and tables")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_\-]+", k) else json.dumps(k)


def _set_line_value(lines: list[str], path: str, value: float, note: str, file: str) -> None:
    """Write ``value`` at dotted ``path`` in place: a ``key = value`` line of its table (or a key of
    an inline table on such a line), its comment kept after ``note``; a key the table lacks is added
    after the table's header."""
    keys = path.split(".")
    table, key = ".".join(keys[:-1]), keys[-1]
    current: str | None = ""
    header_at = None
    candidates: list[tuple[str, str, str | None]] = [(".".join(keys[:-1]), keys[-1], None)]
    if len(keys) >= 2:  # an inline table: table.key = { sub = ... }
        candidates.append((".".join(keys[:-2]), keys[-2], keys[-1]))
    for i, line in enumerate(lines):
        h = _HEADER.match(line)
        if h and not _KEY.match(line):
            current = None if h.group(1) == "[[" else h.group(2).replace('"', "")
            if current == table:
                header_at = i
            continue
        k = _KEY.match(line)
        if not k or current is None:
            continue
        for tab, name, sub in candidates:
            if current != tab or k.group(2).strip('"') != name:
                continue
            val, comment = _split_comment(k.group(3))
            if sub is None and not val.startswith("{"):
                lines[i] = f"{k.group(1)}{k.group(2)} = {_toml_value(value)}"
            elif sub is not None and val.startswith("{"):
                new, count = re.subn(
                    rf"(\b{re.escape(sub)}\s*=\s*)[-+0-9.eE_]+",
                    lambda m: m.group(1) + _toml_value(value),
                    val,
                )
                if not count:
                    continue
                lines[i] = f"{k.group(1)}{k.group(2)} = {new}"
            else:
                continue
            lines[i] = f"{lines[i]:<24s} # {note}" + (f"; before: {comment}" if comment else "")
            return
    if header_at is not None:
        lines.insert(header_at + 1, f"{_toml_key(key)} = {_toml_value(value):<16s} # {note}")
        return
    raise ParameterError(
        f"--fit participant.{path}",
        value,
        f"a value on a line of its own table in {file} (this one cannot be written in place)",
    )


def write_participant(
    result: CalibrationResult, base: str | Path, out: str | Path, rig: str | None = None
) -> Path:
    """Write the participant file ``out``: ``base``'s text (a participant TOML) with the fitted
    values written in place (their comments kept, a note added), a header comment naming the
    command, and a ``[provenance]`` table (:func:`derived_provenance` for the values not fitted,
    ``calibrated`` for the fitted ones: targets, residual, SE, bounds, start, command). The file is
    loaded back (:func:`fesmj.participant.load_participant`) to check it; returns its path."""
    base, out = Path(base), Path(out)
    text = base.read_text()
    data = tomllib.loads(text)
    provenance = derived_provenance(text, data, base.name)
    lines = text.splitlines()
    start = next(
        (i for i, line in enumerate(lines) if re.match(r"^\s*\[\s*provenance\s*\]", line)), None
    )
    if start is not None:  # drop the old [provenance] table (up to the next table header)
        end = next(
            (
                j
                for j in range(start + 1, len(lines))
                if _HEADER.match(lines[j]) and not _KEY.match(lines[j])
            ),
            len(lines),
        )
        del lines[start:end]
    targets = [r["target"] for r in result.residuals]
    summary = "; ".join(_residual_text(r) for r in result.residuals)
    for p, v, se, b in zip(
        result.parameters, result.values, result.se, result.bound_hit, strict=True
    ):
        old = provenance.get(p.path, {})
        was = _lookup(data, p.path)
        note = (
            f"calibrated here (was {_toml_value(was) if was is not None else 'not set'}; "
            "see [provenance])"
        )
        _set_line_value(lines, p.path, v, note, base.name)
        entry: dict[str, Any] = {
            "kind": "calibrated",
            "source": (
                f"fesmj calibrate ({result.method})"
                + (f" on scenario {result.scenario}" if result.scenario else "")
                + f" to {', '.join(targets)}: "
                f"{summary}"
                + (f"; ended at its {b} bound" if b else "")
                + (f"; before: {old.get('kind')}: {old.get('source')}" if old else "")
            ),
            "targets": targets,
            "residual": _residual_number(result),
            "residual_unit": _residual_unit(result),
            "bounds": [p.lower, p.upper],
            "start": result.start[result.parameters.index(p)],
            "command": result.command or "fesmj.fit.calibrate.calibrate (Python)",
        }
        if se is not None:
            entry["se"] = se
        provenance[p.path] = entry
    header = [
        f"# Calibrated by fesmj calibrate from {base.name}: {result.command or '(Python API)'}",
        f"# cost {result.start_cost:.6g} -> {result.cost:.6g}; uncertainty {result.uncertainty}; "
        "every value's provenance is in the [provenance] table at the end.",
    ] + (
        [f"# PARTIAL: best point after {result.evaluations} evaluations (the fit did not end)"]
        if result.partial
        else []
    )
    body = "\n".join(header + lines).rstrip() + "\n\n"
    body += (
        "[provenance]   # dotted path -> "
        "{kind = paper | calibrated | literature | unstated, source, ...}: "
        "fesmj.participant\n"
    )
    body += "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in provenance.items())
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, body)
    loaded = load_participant(rig or "", out)
    for p, v in zip(result.parameters, result.values, strict=True):
        if abs(float(loaded.value(p.path)) - v) > 1e-6 * max(1.0, abs(v)):
            raise CalibrationError(f"{out}: {p.path} reads back as {loaded.value(p.path)}, not {v}")
    assert all(e["kind"] in PROVENANCE_KINDS for e in loaded.provenance.values())
    return out


def _lookup(data: Mapping[str, Any], path: str) -> Any:
    node: Any = data
    for key in path.split("."):
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    return node


def _residual_text(r: Mapping[str, Any]) -> str:
    if "samples" in r:
        return f"{r['target']} RMS error {r['rms_error']:.4g} {r['unit']}".rstrip()
    return (
        f"{r['target']} simulated {r['simulated']:.6g} vs {r['target_value']:.6g} {r['unit']} "
        f"(residual {r['residual']:+.3g})"
    )


def _residual_number(result: CalibrationResult) -> float:
    """One residual figure for a provenance entry: the RMS of the residuals (simulated - target, or
    the record's RMS errors), in the targets' units."""
    key = "rms_error" if result.residuals and "samples" in result.residuals[0] else "residual"
    values = [r[key] for r in result.residuals]
    return float(math.sqrt(sum(v * v for v in values) / len(values))) if values else 0.0


def _residual_unit(result: CalibrationResult) -> str:
    units = sorted({r["unit"] for r in result.residuals})
    return units[0] if len(units) == 1 else ", ".join(units)


def participant_file(rig: str, participant: str) -> Path:
    """The file of ``participant`` of ``rig`` (or the path it names)."""
    from fesmj.models import participants_dir

    path = Path(participant)
    return path if path.suffix == ".toml" else participants_dir(rig) / f"{participant}.toml"
