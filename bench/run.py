"""Benchmarks (not tests): wall time of whole `mrdesign synth` processes, median of repeats.

    make bench            # or: .venv/bin/python bench/run.py [--repeats N]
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

ROOT = Path(__file__).resolve().parents[1]
CASES = [("paper", ROOT / "specs/paper.yaml", None),
         ("paper-hold (10 it.)", ROOT / "specs/paper-hold.yaml", 10)]


def run_case(spec: Path, iterations: int | None, repeats: int):
    times, doc = [], None
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeats):
            cmd = [sys.executable, "-m", "mrdesign.cli", "synth", str(spec), "--quiet",
                   "--out", str(Path(d) / "r")]
            if iterations is not None:
                cmd += ["--iterations", str(iterations)]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True)
            times.append(time.perf_counter() - t0)
            doc = json.loads((Path(d) / "r.json").read_text())
    return statistics.median(times), doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"{'case':22} {'M':>4} {'N_d':>4} {'iter':>5} {'wall s':>8} {'s/iter':>7} "
          f"{'gamma':>10}")
    for name, spec, its in CASES:
        wall, doc = run_case(spec, its, args.repeats)
        n_it = max(doc["iterations"], 1)
        print(f"{name:22} {doc['M']:>4} {doc['dimensions']['N_d']:>4} {doc['iterations']:>5} "
              f"{wall:>8.2f} {wall / n_it:>7.3f} {doc['gamma']:>10.4f}")
    print(f"(median of {args.repeats} runs of the whole process)")


if __name__ == "__main__":
    main()
