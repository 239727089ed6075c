"""Benchmark of the sampling-rate study (``mrdesign rates``) on corpus plants.

    .venv/bin/python bench/rates.py             # run by make bench (about 5 minutes on 2 cores)
    .venv/bin/python bench/rates.py --dask      # also the 200 schedules on a local Dask cluster

Cases, each a corpus plant of bench/plants/ with a rates: block added here:

- ac5-18: 3 x 3 x 2 candidates (18 schedules, M <= 12); every γ* is checked against the bound
  of the schedule's own spec (`mrdesign bound`'s function, in this process), and ``--design 3``
  designs the three cheapest front schedules (each γ against its γ*).
- dis4-200: 5 x 5 x 4 x 2 candidates of a 6-state plant (200 schedules, M = 12); with
  ``--dask`` the same study on a LocalCluster of 2 one-thread workers, its rows against the
  local ones.

Each study runs as `mrdesign rates --jobs 2 --json` in a fresh process, timed. The table goes
to stdout and, with the machine and the date, to bench/results/rates-MACHINE.json;
docs/generate.py puts the newest into bench/README.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
sys.path.insert(0, str(BENCH))
sys.path.insert(0, str(ROOT))

from run import write_results  # noqa: E402

CASES = {
    "ac5-18": ("ac5", {"sensors": {"y1": [1, 2, 3], "y2": [1, 2, 4]},
                       "actuators": {"u1": [1, 2]}, "cost": {"y1": 1, "y2": 2, "u1": 3}}, 3),
    "dis4-200": ("dis4", {"sensors": {"y1": [1, 2, 3, 4, 6], "y2": [1, 2, 3, 4, 6]},
                          "actuators": {"u1": [1, 2, 3, 4], "u3": [1, 2]}}, 0),
}


def _study(spec: Path, design: int, extra: list[str]) -> tuple[dict, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mrdesign.cli", "rates", str(spec), "--json",
                           "--out", str(spec.with_suffix("")), "--design", str(design), *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr else
                           f"exit {proc.returncode}")
    return json.loads(proc.stdout), wall


def _bound_check(spec: Path, doc: dict) -> float:
    """The largest relative difference of a row's γ* from the bound of its own spec."""
    from mrdesign.api import bound_file
    from mrdesign.rates import rate_study
    from mrdesign.spec import load_spec

    full = rate_study(load_spec(spec))           # the rows with their specs
    worst = 0.0
    for row in full.rows:
        path = spec.with_name(f"row{row['index']}.yaml")
        path.write_text(full.row_spec_text(row))
        b, _, _ = bound_file(path)
        mine = next(r for r in doc["rows"] if r["index"] == row["index"])["gamma_star"]
        worst = max(worst, abs(b["gamma_bound"] - mine) / b["gamma_bound"])
    return worst


def _dask_rows(spec: Path) -> tuple[dict, float]:
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        return _study(spec, 0, ["--executor", "dask", "--scheduler", cluster.scheduler_address])


def case_row(name: str, dask: bool) -> dict:
    plant, rates, design = CASES[name]
    with tempfile.TemporaryDirectory() as tmp:
        data = yaml.safe_load((BENCH / "plants" / f"{plant}.yaml").read_text())
        data.pop("expect", None)
        data["name"] = name
        data["rates"] = rates
        spec = Path(tmp) / f"{name}.yaml"
        spec.write_text(yaml.safe_dump(data, sort_keys=False))
        doc, wall = _study(spec, design, ["--jobs", "2"])
        rows = doc["rows"]
        designed = [r["design"] for r in sorted(rows, key=lambda r: r["cost"]) if "design" in r]
        row = {"case": name, "plant": plant, "n": len(data["plant"]["A"]),
               "schedules": len(rows), "max_M": max(r["M"] or 0 for r in rows),
               "with_bound": sum(r["gamma_star"] is not None for r in rows),
               "front": len(doc["front"]), "wall_s": wall,
               "designs": [{"gamma": d["gamma"], "verified": d["verified"], "gap": d["gap"]}
                           for d in designed]}
        if len(rows) <= 30:
            row["max_rel_diff_to_bound"] = _bound_check(spec, doc)
        if dask and len(rows) > 30:
            ddoc, dwall = _dask_rows(spec)
            by = {r["index"]: r["gamma_star"] for r in rows}
            row["dask_wall_s"] = dwall
            row["dask_max_rel_diff"] = max(
                abs(r["gamma_star"] - by[r["index"]]) / by[r["index"]]
                for r in ddoc["rows"] if r["gamma_star"] is not None)
        return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="", help="results file [bench/results/rates-MACHINE.json]")
    ap.add_argument("--dask", action="store_true", help="also the large case on a local Dask "
                                                        "cluster of 2 workers")
    args = ap.parse_args()
    print(f"{'case':9} {'n':>2} {'schedules':>9} {'M≤':>3} {'with γ*':>7} {'front':>5} "
          f"{'wall s':>7} {'Δ bound':>8} {'designs γ/γ*':>20} {'dask s':>7}")
    rows = []
    for name in CASES:
        r = case_row(name, args.dask)
        rows.append(r)
        gaps = " ".join(f"{d['gap']:.6f}" + ("" if d["verified"] else "?") for d in r["designs"])
        diff = r.get("max_rel_diff_to_bound")
        print(f"{r['case']:9} {r['n']:>2} {r['schedules']:>9} {r['max_M']:>3} "
              f"{r['with_bound']:>7} {r['front']:>5} {r['wall_s']:>7.1f} "
              f"{'' if diff is None else f'{diff:.1e}':>8} {gaps:>20} "
              f"{r.get('dask_wall_s', float('nan')):>7.1f}", flush=True)
    write_results("rates", rows, args.out)


if __name__ == "__main__":
    main()
