"""Validation time against the number of variables (issue 27 §5).

System: one FMI 2.0 co-simulation FMU with one input and N Real outputs, every output
recorded with ``["*"]`` (``tests/fmu_tools.py`` ``many_outputs_fmu``; its binary is an
empty file, since validation instantiates nothing). Timed: ``validate_system`` alone,
opening the FMU included (its archive is extracted once, before timing, as a second
validation in one process finds it so).

The baseline is the smallest N, measured in the same run: each row gives the time per
variable and its ratio to the baseline's, 1 for a linear validation (a quadratic one's
ratio grows with N: a list search per recorded name gave 8.4 s at 20 000 and 66 s at
60 000 variables, before issue 27).

    python benchmarks/bench_validation.py [--sizes 1000,10000,50000,200000] [--repeat 3] [--out PATH]
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

DEFAULT_OUT = REPO / "build" / "bench" / "validation.md"
DEFAULT_SIZES = (1_000, 10_000, 50_000, 200_000)


def time_validation(fmu: Path, repeat: int) -> float:
    """The best of ``repeat`` wall times [s] of validating the system of ``fmu``."""
    from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec
    from cosim.validation import validate_system

    spec = SystemSpec(
        [ComponentSpec("c", fmu)], SimulationSpec(step=0.1, stop=1.0), record=RecordSpec(("*",))
    )
    validate_system(spec)  # extracts the archive once
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        gc.disable()
        try:
            t0 = time.perf_counter()
            validate_system(spec)
            best = min(best, time.perf_counter() - t0)
        finally:
            gc.enable()
    return best


def run(sizes: list[int], repeat: int) -> dict:
    from tests.fmu_tools import many_outputs_fmu

    rows = []
    with tempfile.TemporaryDirectory(prefix="atvsim-bench-validation-") as tmp:
        for n in sizes:
            fmu = many_outputs_fmu(Path(tmp) / f"many_{n}.fmu", n)
            seconds = time_validation(fmu, repeat)
            rows.append({"variables": n + 1, "seconds": seconds})
            print(f"{n + 1:>8} variables: {seconds:.3f} s", flush=True)
    base = rows[0]["seconds"] / rows[0]["variables"]
    for row in rows:
        row["us_per_variable"] = 1e6 * row["seconds"] / row["variables"]
        row["ratio"] = row["seconds"] / row["variables"] / base
    return {"repeat": repeat, "rows": rows}


def render(results: dict) -> str:
    lines = [
        "# Validation time against the number of variables",
        "",
        'One FMU, N Real outputs recorded with `["*"]`; `validate_system` timed alone, best of '
        f"{results['repeat']}. Ratio: time per variable over the smallest system's, measured in "
        "the same run (1: linear).",
        "",
        "| variables | time [s] | per variable [µs] | ratio to the baseline |",
        "|---:|---:|---:|---:|",
    ]
    for i, row in enumerate(results["rows"]):
        ratio = "baseline" if i == 0 else f"{row['ratio']:.2f}"
        per = f"{row['us_per_variable']:.1f}"
        lines.append(f"| {row['variables']} | {row['seconds']:.3f} | {per} | {ratio} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), help="numbers of outputs")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="markdown report; the JSON beside it")
    args = parser.parse_args(argv)
    sizes = sorted(int(s) for s in args.sizes.split(","))
    results = run(sizes, args.repeat)
    report = render(results)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(report, encoding="utf-8")
    args.out.with_suffix(".json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
