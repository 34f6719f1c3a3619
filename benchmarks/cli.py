"""Command-line latency: what a user waits for, start-up included.

Times, as fresh processes, ``saypaint passes`` (every step listed with its options),
``saypaint --help``, ``saypaint compile examples/girl_on_grass.svg`` (44 strokes) and ``saypaint
inspect`` of its job file, median of ``--repeats`` runs each, and splits compile's wall time into
the passes' own time (their ``wall_s`` in the file's provenance) and the rest (start-up, imports,
writing).

    python benchmarks/cli.py [--repeats 5] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from saypaint.job.mcapio import read_job_file

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "girl_on_grass.svg"


def wall_s(args: list[str]) -> float:
    """Seconds one ``saypaint`` command takes as its own process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "saypaint.cli", *args], check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="runs of each command (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        job = str(Path(tmp) / "job.mcap")
        runs = {"passes": [], "help": [], "compile": [], "inspect": []}
        passes_s = []
        for _ in range(args.repeats):
            runs["passes"].append(wall_s(["passes"]))
            runs["help"].append(wall_s(["--help"]))
            runs["compile"].append(wall_s(["compile", str(EXAMPLE), "-o", job, "-q"]))
            passes_s.append(sum(r.wall_s for r in read_job_file(Path(job)).job.provenance.passes))
            runs["inspect"].append(wall_s(["inspect", job]))
    out = {f"{k}_s": statistics.median(v) for k, v in runs.items()}
    out["compile_passes_s"] = statistics.median(passes_s)
    out["compile_overhead_s"] = out["compile_s"] - out["compile_passes_s"]
    out["runs_s"] = runs
    if args.json:
        print(json.dumps(out))
        return
    print(f"{'command':<44} {'median s':>9} {'range s':>14}")
    for name, label in (("passes", "saypaint passes"), ("help", "saypaint --help"),
                        ("compile", f"saypaint compile {EXAMPLE.name}"),
                        ("inspect", "saypaint inspect job.mcap")):
        v = runs[name]
        print(f"{label:<44} {out[name + '_s']:>9.2f} {min(v):>6.2f}–{max(v):<6.2f}")
    print(f"compile: {out['compile_passes_s']:.2f} s in its passes, {out['compile_overhead_s']:.2f} s start-up, "
          f"imports and writing (medians of {args.repeats})")


if __name__ == "__main__":
    main()
