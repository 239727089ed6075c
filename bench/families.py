"""Benchmark of the design for a family of plants (``models:``): one controller for every model
against the design for the nominal plant alone.

    .venv/bin/python bench/families.py          # run by make bench (about 2 minutes)

For each family (specs/two-mass.yaml and bench/families/*.yaml): `mrdesign synth` of the family
and of its nominal plant alone (the spec without ``models:``), each in a fresh process with
``--no-bound``, timed in ``--repeat`` alternating rounds (family, nominal, family, ...; the
walls and their ratio are the medians, so a machine slowing through the run weighs on both
alike); `mrdesign analyze NOMINAL.npz --spec FAMILY` gives the nominal design's
worst γ over the family; the family's lower bound (the largest model's γ*) is computed in this
process. The table goes to stdout and, with the machine and the date, to
bench/results/families-MACHINE.json; docs/generate.py puts the newest into bench/README.md.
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

import yaml

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
sys.path.insert(0, str(BENCH))
sys.path.insert(0, str(ROOT))

from run import write_results  # noqa: E402


def _synth(spec: Path, out: Path) -> tuple[dict, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mrdesign.cli", "synth", str(spec), "--quiet",
                           "--no-bound", "--out", str(out)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1) or not out.with_suffix(".json").exists():
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr else
                           f"exit {proc.returncode}")
    return json.loads(out.with_suffix(".json").read_text()), wall


def family_row(spec: Path, repeat: int) -> dict:
    """The family's design and the nominal design, side by side (median walls of ``repeat``
    alternating rounds)."""
    from mrdesign.design.bound import family_bound_summary
    from mrdesign.spec import load_spec

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = yaml.safe_load(spec.read_text())
        data.pop("models")
        data.pop("expect", None)
        nominal_spec = tmp / "nominal.yaml"
        nominal_spec.write_text(yaml.safe_dump(data))
        walls, nominal_walls = [], []
        for _ in range(repeat):
            fam, wall = _synth(spec, tmp / "family")
            nom, nominal_wall = _synth(nominal_spec, tmp / "nominal")
            walls.append(wall)
            nominal_walls.append(nominal_wall)
        proc = subprocess.run([sys.executable, "-m", "mrdesign.cli", "analyze",
                               str(tmp / "nominal.npz"), "--spec", str(spec), "--json"],
                              capture_output=True, text=True)
        on_family = json.loads(proc.stdout)
    bound = family_bound_summary(load_spec(spec))
    worst_nominal = max(m["lifted_hinf_norm"] for m in on_family["models"])
    gb = bound.get("gamma_bound")
    return {"case": fam["spec"]["name"], "models": len(fam["models"]),
            "n": fam["dimensions"]["n"], "M": fam["M"], "iterations": fam["iterations"],
            "wall_s": statistics.median(walls), "walls_s": walls, "gamma": fam["gamma"], "worst_model": fam["worst_model"],
            "verified": fam["ok"], "status": fam["status"],
            "nominal_wall_s": statistics.median(nominal_walls),
            "nominal_walls_s": nominal_walls, "nominal_gamma": nom["gamma"],
            "nominal_worst": worst_nominal, "nominal_worst_model": on_family["worst_model"],
            "family_bound": gb, "price": fam["gamma"] / gb if gb else None,
            "time_ratio": statistics.median(w / v for w, v in zip(walls, nominal_walls)),
            "repeat": repeat}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="", help="results file "
                                              "[bench/results/families-MACHINE.json]")
    ap.add_argument("--repeat", type=int, default=3,
                    help="alternating rounds per family; the walls are their medians [3]")
    args = ap.parse_args()
    specs = [ROOT / "specs" / "two-mass.yaml"] + sorted((BENCH / "families").glob("*.yaml"))
    print(f"{'family':10} {'models':>6} {'n':>3} {'M':>3} {'wall s':>7} {'worst γ':>9} "
          f"{'nominal s':>9} {'nominal γ':>9} {'its worst':>9} {'max γ*':>8} {'ratio':>6}")
    rows = []
    for spec in specs:
        r = family_row(spec, args.repeat)
        rows.append(r)
        print(f"{r['case']:10} {r['models']:>6} {r['n']:>3} {r['M']:>3} {r['wall_s']:>7.1f} "
              f"{r['gamma']:>9.5g} {r['nominal_wall_s']:>9.1f} {r['nominal_gamma']:>9.5g} "
              f"{r['nominal_worst']:>9.5g} {r['family_bound'] or float('nan'):>8.5g} "
              f"{r['time_ratio']:>6.2f}", flush=True)
    write_results("families", rows, args.out)


if __name__ == "__main__":
    main()
