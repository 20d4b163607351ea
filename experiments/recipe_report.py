"""The recipe study's table and plot from run folders and from readings recorded as CSV.

    python experiments/recipe_report.py --run "cpu recipe (EPYC, fp32)=runs/vision_ship" \
        --readings experiments/results/recipe_cpu_2026-12-18.csv --marks 15 30 60 \
        --out docs/img/recipe_curves.png --table docs/img/recipe_table.md

``--run LABEL=DIR`` reads a training run's ``metrics.csv`` (validation rows: CPU-seconds of training,
attitude and rate ratios to the mean label) and its ``last.pt`` (frames per CPU-second);
``--readings FILE`` reads rows ``row,cpu_minutes,attitude_ratio,rate_ratio`` (lines starting with
``#`` are comments: say there where the figures come from). The table gives, per line, the validation
at each CPU-minute mark (the last one at or before it, as ``experiments/budget.py`` reads a study)
and the best validation, each with the CPU-minutes it was taken at; the plot draws every line against
CPU-minutes.

Design choices:
- Runs that were not made with ``run_study.py`` (a shipped estimator's training, readings kept from a
  session whose folders are gone) belong in the same picture, so the inputs are files, not a study.
- A reading is never interpolated; a mark a line did not reach is left empty.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from budget import curve, plot_curves, ratio_pair, readings, train_throughput, validation_rows

from spiking_attitude.errors import InputError
from spiking_attitude.train.run_dir import write_text_atomic


def read_readings(path: Path) -> dict[str, list[dict[str, float]]]:
    """Rows of a readings CSV grouped by ``row``, as validation rows (``cpu_s`` in seconds)."""
    if not path.is_file():
        raise InputError(path, None, "a CSV of recorded readings", "no such file")
    lines = [line for line in path.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
    grouped: dict[str, list[dict[str, float]]] = {}
    for number, row in enumerate(csv.DictReader(lines), start=1):
        try:
            grouped.setdefault(row["row"], []).append(
                {
                    "cpu_s": float(row["cpu_minutes"]) * 60.0,
                    "attitude_ratio": float(row["attitude_ratio"]),
                    "rate_ratio": float(row["rate_ratio"]),
                    "step": 0.0,
                }
            )
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(
                path, f"row {number}", "row,cpu_minutes,attitude_ratio,rate_ratio with numbers", repr(row)
            ) from error
    return grouped


def _cell(reading: dict[str, float]) -> str:
    """``att / rate (at CPU-min)``: the CPU-minutes say which validation a mark's figure is."""
    return f"{ratio_pair(reading)} ({reading['cpu_minutes']:.0f})"


def table(lines: dict[str, dict], marks: list[float]) -> str:
    header = ["line", "frames / CPU-s", "CPU-min run"] + [f"{m:g} CPU-min (att / rate)" for m in marks]
    out = ["| " + " | ".join([*header, "best (att / rate, at CPU-min)"]) + " |"]
    out.append("|" + "---|" * (len(header) + 1))
    for label, line in lines.items():
        cells = [label, line["fps"], line["minutes"]]
        for mark in marks:
            r = line["readings"].get(f"{mark:g}")
            cells.append(_cell(r) if r else "")
        best = min(line["rows"], key=lambda r: r["attitude_ratio"], default=None)
        cells.append(f"{ratio_pair(best)} ({best['cpu_s'] / 60:.0f})" if best else "")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", action="append", default=[], metavar="LABEL=DIR")
    parser.add_argument("--readings", action="append", default=[], type=Path, metavar="CSV")
    parser.add_argument("--marks", nargs="+", type=float, default=[15, 30, 60])
    parser.add_argument("--out", type=Path, required=True, help="the plot (PNG)")
    parser.add_argument("--table", type=Path, help="also write the table (Markdown) here")
    parser.add_argument("--title", default="validation ratio against training CPU-minutes")
    args = parser.parse_args(argv)
    lines: dict[str, dict] = {}
    for item in args.run:
        label, sep, folder = item.partition("=")
        if not sep or not Path(folder, "metrics.csv").is_file():
            raise InputError(folder or item, "--run", "LABEL=DIR with DIR/metrics.csv", item)
        rows = [r for r in validation_rows(Path(folder)) if "attitude_ratio" in r and "cpu_s" in r]
        throughput = train_throughput(Path(folder)) or {}
        lines[label] = {
            "rows": rows,
            "fps": f"{throughput['frames_per_cpu_s']:.0f}" if throughput else "",
            "minutes": f"{throughput['cpu_minutes']:.0f}" if throughput else "",
        }
    for path in args.readings:
        for label, rows in read_readings(path).items():
            lines[f"{label} ({path.stem})"] = {
                "rows": rows,
                "fps": "",
                "minutes": f"{rows[-1]['cpu_s'] / 60:.0f}",
            }
    for line in lines.values():
        line["readings"] = readings(line["rows"], args.marks)
    plot_curves({label: curve(line["rows"]) for label, line in lines.items()}, args.out, args.title)
    text = table(lines, args.marks)
    if args.table:
        write_text_atomic(args.table, text)
    print(text, end="")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
