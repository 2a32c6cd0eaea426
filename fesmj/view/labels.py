"""Human labels for what the figures show: record columns as legend entries and metric keys as
axis labels, with the unit written the way a reader expects.

Record columns and metric keys are addresses (``controller/adaptive-admittance/cadence_rpm_left``,
``admitted_cadence_error_sd_rpm``); a legend or an axis label says what the quantity is. The unit
lives on the axis, so a legend entry drops it; the parts that every column of a panel shares (the
``controller/adaptive-admittance`` prefix, the ``delivered`` suffix) are said once by the panel's
title and left out of each entry.
"""

from __future__ import annotations

from collections.abc import Sequence

#: Metric-key suffix -> the unit it names (fesmj's metric keys end in their unit).
METRIC_UNITS = {
    "rpm": "RPM",
    "deg": "deg",
    "deg_s": "deg/s",
    "ms": "ms",
    "s": "s",
    "pct": "%",
    "percent": "%",
    "ma": "mA",
    "us": "µs",
    "n": "N",
    "nm": "N m",
    "n_m": "N m",
    "a": "A",
    "w": "W",
    "hz": "Hz",
    "j": "J",
}

#: Words written as their abbreviation (upper case) or spelled out.
WORDS = {
    "sd": "SD",
    "rms": "RMS",
    "rmse": "RMSE",
    "sse": "SSE",
    "srt": "successful run time",
    "emd": "EMD",
    "fes": "FES",
    "fc": "FC",
    "pd": "PD",
    "nn": "NN",
    "q_d": "desired",
    "xi_dot": "admitted cadence error",
    "u_e": "motor current",
    "u_h": "stimulation",
    "qd": "desired",
}

#: Signal names (a column's last part) and what a reader calls them.
SIGNALS = {
    "q_d": "desired",
    "error": "error",
    "delivered": "delivered",
    "command": "command",
}

#: Unit tokens left out of legend entries (the axis carries the unit).
UNIT_TOKENS = {"rpm", "deg", "rad", "ma", "us", "nm", "n"}


def _words(name: str) -> str:
    """``cadence_rpm_left`` -> ``cadence left``: underscores to spaces, unit tokens dropped,
    abbreviations in capitals."""
    if name in WORDS:
        return WORDS[name]
    for phrase in sorted((w for w in WORDS if "_" in w), key=len, reverse=True):
        name = name.replace(phrase, WORDS[phrase].replace(" ", "~"))
    tokens = [t for t in name.replace("-", " ").replace("_", " ").split() if t]
    kept = [t for t in tokens if t.lower() not in UNIT_TOKENS] or tokens
    return " ".join(WORDS.get(t.lower(), t).replace("~", " ") for t in kept)


def column_labels(columns: Sequence[str]) -> list[str]:
    """Legend entries for the record ``columns`` plotted together in one panel.

    The address parts shared by every column (a common prefix such as ``stim`` or
    ``controller/adaptive-admittance``, a common last part such as ``delivered``) are dropped; what
    is left is said in words. ``controller/rise/q_d`` beside ``sensor/knee_angle`` gives
    ``desired (rise)`` and ``knee angle``; ``stim/ch1/delivered`` beside ``stim/ch2/delivered``
    gives ``ch1`` and ``ch2``."""
    parts = [c.split("/") for c in columns]
    if len(parts) > 1:
        prefix = 0
        while all(len(p) > prefix + 1 for p in parts) and len({p[prefix] for p in parts}) == 1:
            prefix += 1
        suffix = 0
        while (
            all(len(p) > prefix + suffix + 1 for p in parts)
            and len({p[-1 - suffix] for p in parts}) == 1
        ):
            suffix += 1
        parts = [p[prefix : len(p) - suffix] for p in parts]
    labels = []
    for column, p in zip(columns, parts, strict=True):
        kind, rest = (p[0], p[1:]) if len(p) > 1 else ("", p)
        if kind == "controller" and len(rest) >= 2:
            owner, signal = rest[0], "/".join(rest[1:])
            labels.append(f"{SIGNALS.get(signal, _words(signal))} ({owner})")
        elif kind in {"sensor", "joint", "muscle", "stim", "motor", "pattern", "controller"}:
            labels.append(" ".join(_words(x) for x in rest) or _words(kind))
        else:
            labels.append(" ".join(_words(x) for x in p) or column)
    return labels


def metric_unit(key: str) -> tuple[str, str]:
    """(``key`` without its unit suffix, the unit shown): ``admitted_cadence_error_sd_rpm`` ->
    (``admitted_cadence_error_sd``, ``RPM``), ``effectiveness_Nm_per_us`` -> (``effectiveness``,
    ``N m/µs``); a key without a known unit suffix -> (key, "")."""
    head, per, tail = key.rpartition("_per_")
    if per and tail.lower() in METRIC_UNITS:
        name, unit = metric_unit(head)
        if unit:
            return name, f"{unit}/{METRIC_UNITS[tail.lower()]}"
    for suffix in sorted(METRIC_UNITS, key=len, reverse=True):
        if key.lower().endswith("_" + suffix):
            return key[: -len(suffix) - 1], METRIC_UNITS[suffix]
    return key, ""


def metric_label(key: str) -> str:
    """An axis label for a metric key: ``admitted_cadence_error_sd_rpm`` -> ``admitted cadence
    error SD (RPM)``, ``srt_s`` -> ``successful run time (s)``; a label already in words (it has
    a space) is kept."""
    if " " in key:
        return key
    name, unit = metric_unit(key)
    words = " ".join(WORDS.get(t.lower(), t) for t in name.split("_") if t)
    return f"{words} ({unit})" if unit else words
