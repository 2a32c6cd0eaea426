"""``fesmj compare RUN [RUN ...] [--out DIR]``: runs of one scenario side by side
(:mod:`fesmj.experiment.compare`), printed as one table and written as ``compare.md``,
``compare.png`` and ``compare.json`` (strict JSON) into ``--out`` (default: ``compare/`` beside the
first run, i.e. ``OUT/<scenario>/compare/``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from fesmj.engine.output_files import real_folder
from fesmj.engine.record import strict_json, write_atomic
from fesmj.experiment.compare import RunComparison, compare_runs
from fesmj.experiment.report import print_table


def _cell(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def paper_table(result: RunComparison) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the table beside the paper: quantity, row, each arm, the paper's."""
    header = ["quantity", "row", *(a.label for a in result.arms), "paper"]
    rows = []
    for r in result.paper_rows:
        paper = _cell(r["paper"])
        if r["paper"] is not None and r["paper_sd"] is not None:
            paper += f" +/- {r['paper_sd']:.3g}"
        if r["paper"] is not None and r["statistic"] == "median":
            paper += " (median)"
        rows.append([r["quantity"], r["row"], *(_cell(v) for v in r["values"]), paper])
    return header, rows


def paired_lines(result: RunComparison) -> list[str]:
    """One line per paired test (or why there is none)."""
    lines = []
    for p in result.paired:
        if "note" in p:
            lines.append(f"{p['arms'][1]} vs {p['arms'][0]}: {p['note']}")
        elif "t" in p:
            lines.append(
                f"{p['arms'][1]} - {p['arms'][0]}, {p['metric']}: mean difference "
                f"{p['mean_difference']:+.4g} over {p['n']} participants; paired t-test "
                f"t = {_cell(p['t'])}, p = {_cell(p['p_t'])}; Wilcoxon W = {_cell(p['W'])}, "
                f"p = {_cell(p['p_wilcoxon'])}"
            )
    return lines


def markdown(result: RunComparison, chart: Path | None) -> str:
    """``compare.md``: the runs, the table beside the paper, the paired tests, every summary
    metric."""

    def table(header: list[str], rows: list[list[str]]) -> list[str]:
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return out + ["| " + " | ".join(r) + " |" for r in rows]

    lines = [f"# {result.scenario}: {len(result.runs)} run(s) side by side", "", "Runs:", ""]
    lines += [f"{i}. `{run.folder}`" for i, run in enumerate(result.runs, 1)]
    lines += ["", "Arms (a run's controller): " + ", ".join(a.label for a in result.arms), ""]
    if chart is not None:
        lines += [f"![{result.scenario}]({chart.name})", ""]
    header, rows = paper_table(result)
    if rows:
        lines += ["## Beside the paper", "", *table(header, rows), ""]
    tests = paired_lines(result)
    if tests:
        lines += ["## Paired over participants", "", *(f"- {t}" for t in tests), ""]
        lines += [
            "The virtual participants are deterministic: a p-value says how consistent the "
            "direction of a difference is across participants, not a population effect.",
            "",
        ]
    metric_header = ["row", "metric", *(a.label for a in result.arms)]
    metric_rows = [[r["row"], r["metric"], *map(_cell, r["values"])] for r in result.metric_rows]
    lines += ["## Every summary metric", "", *table(metric_header, metric_rows), ""]
    return "\n".join(lines)


def as_json(result: RunComparison) -> dict[str, Any]:
    """``compare.json``'s content."""
    return {
        "scenario": result.scenario,
        "runs": [str(run.folder) for run in result.runs],
        "arms": [
            {"label": a.label, "controller": a.controller, "run": str(a.run.folder)}
            for a in result.arms
        ],
        "beside_paper": result.paper_rows,
        "metrics": result.metric_rows,
        "paired": result.paired,
    }


def write(result: RunComparison, out: Path) -> list[Path]:
    """Write ``compare.png``, ``compare.md`` and ``compare.json`` into ``out``; their paths."""
    from fesmj.view.compare_figure import comparison_chart

    out = real_folder(out)
    chart = comparison_chart(
        result.paper_rows,
        [a.label for a in result.arms],
        out / "compare.png",
        f"{result.scenario}: {', '.join(a.label for a in result.arms)} beside the paper",
    )
    write_atomic(out / "compare.md", markdown(result, chart))
    write_atomic(out / "compare.json", strict_json(as_json(result)))
    return [p for p in (chart, out / "compare.md", out / "compare.json") if p is not None]


def add_parser(subparsers) -> None:
    """Register ``fesmj compare``."""
    p = subparsers.add_parser(
        "compare",
        help="runs of one scenario side by side: one table, one chart, the paper's values, paired "
        "statistics over participants",
    )
    p.add_argument(
        "runs",
        nargs="+",
        metavar="RUN",
        type=Path,
        help="a run folder (OUT/SCENARIO/RUN-ID), a scenario folder (all its runs) or "
        "OUT/SCENARIO/latest",
    )
    p.add_argument("--out", type=Path, help="folder for compare.md/.png/.json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Compare, print the table and the paired tests, write the files; exit status 0."""
    result = compare_runs(args.runs)
    header, rows = paper_table(result)
    title = f"\n{result.scenario}: {', '.join(a.label for a in result.arms)}"
    if rows:
        print_table(title + " beside the paper", header, rows, labels=2)
    else:
        metric_rows = [
            [r["row"], r["metric"], *map(_cell, r["values"])] for r in result.metric_rows
        ]
        print_table(
            title, ["row", "metric", *(a.label for a in result.arms)], metric_rows, labels=2
        )
    for line in paired_lines(result):
        print(line)
    for a in result.arms:
        print(f"{a.label}: run {a.run.folder}")
    out = args.out or result.runs[0].folder.parent / "compare"
    for path in write(result, out):
        print(f"compare: {path}")
    return 0
