"""Benchmarks (not tests): wall time and peak memory of whole `mrdesign synth` processes.

    make bench                          # the table (about 5 minutes)
    .venv/bin/python bench/run.py --full --repeats 3

Each case runs `python -m mrdesign.cli synth SPEC --quiet --no-bound` in a fresh process
(the median wall time of --repeats runs for the paper's cases, one run for the others; every
run's time is in the results file; peak RSS of the child from wait4); the first row is
`synth specs/paper.yaml --quiet`, which also computes the optimality bound. The table goes to
stdout and, with the machine's description and the date, to bench/results/MACHINE.json (one
file per machine, replaced by each run; docs/generate.py puts the newest into README.md);
with matplotlib, bench/scaling.png plots s/iteration against M and against n.

``--instructions N`` adds the instructions the paper's synthesis executes (valgrind's
callgrind, without a BLAS thread pool and with a fixed hash seed: repeatable to about 5e-5
whatever else the machine does, and the same on any x86-64 machine whose kernels OpenBLAS
picks alike), at N iterations and at 0, so that changes can be compared between machines of
different speed (about 2 minutes for N = 20).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
BENCH = Path(__file__).resolve().parent


def random_spec(n: int, M: int, seed: int) -> dict:
    """n states, 2 inputs and 2 outputs, channel periods whose lcm is M."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A *= 1.05 / np.abs(np.linalg.eigvals(A)).max()
    periods = {6: (2, 3, 1, 6), 12: (2, 3, 4, 12), 24: (8, 3, 2, 4), 60: (4, 5, 2, 3),
               120: (8, 5, 3, 2)}[M]
    chans = [{"period": p, "offset": int(rng.integers(0, p))} for p in periods]
    return {"name": f"random-n{n}-M{M}",
            "plant": {"A": A.tolist(), "B": rng.normal(size=(n, 2)).tolist(),
                      "C": rng.normal(size=(2, n)).tolist()},
            "sensors": chans[:2], "actuators": chans[2:]}


#: the row of a case that produced no result (timed out or failed)
_NO_RESULT = {"M": None, "n": None, "N_d": None, "formulation": "-", "iterations": None,
              "s_per_iteration": float("nan"), "gamma": float("nan"),
              "peak_rss_mib": float("nan")}


def run_case(spec: Path, iterations: int | None, repeats: int, timeout: float,
             bound: bool = False) -> dict:
    """Median wall time and peak RSS of ``repeats`` runs; a run longer than ``timeout`` s is
    killed and the case reported as timed out."""
    times, rss, doc = [], [], None
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeats):
            cmd = [sys.executable, "-m", "mrdesign.cli", "synth", str(spec), "--quiet",
                   "--out", str(Path(d) / "r")] + ([] if bound else ["--no-bound"])
            if iterations is not None:
                cmd += ["--iterations", str(iterations)]
            t0 = time.perf_counter()
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            # a blocking wait4 (exact end time and the child's rusage); a timer kills it
            killer = threading.Timer(timeout, proc.kill)
            killer.start()
            _, status, usage = os.wait4(proc.pid, 0)
            elapsed = time.perf_counter() - t0
            killer.cancel()
            proc.returncode = os.waitstatus_to_exitcode(status)
            if elapsed >= timeout:
                return {**_NO_RESULT, "wall_s": float(timeout), "status": "timeout"}
            times.append(elapsed)
            rss.append(usage.ru_maxrss / 1024.0)  # KiB -> MiB
            out = Path(d) / "r.json"
            if proc.returncode not in (0, 1) or not out.exists():
                # a run that wrote no result (a solver failure, exit 1; a crash): the case is
                # reported as failed with synth's own message, and the table goes on
                err = proc.stderr.read().decode().strip().splitlines()
                return {**_NO_RESULT, "wall_s": elapsed, "status": "failed",
                        "error": err[-1] if err else f"exit code {proc.returncode}"}
            doc = json.loads(out.read_text())
    wall = statistics.median(times)
    it = max(doc["iterations"], 1)
    return {"M": doc["M"], "n": doc["dimensions"]["n"], "N_d": doc["dimensions"]["N_d"],
            "formulation": doc["formulation"], "iterations": doc["iterations"],
            "wall_s": wall, "s_per_iteration": doc["timings"]["iterations_s"] / it,
            "gamma": doc["gamma"], "peak_rss_mib": max(rss), "status": doc["status"],
            "kernel": doc["solver"].get("barrier_kernel", "numpy"),
            "m": doc["dimensions"]["m"], "q": doc["dimensions"]["q"],
            "gamma_bound": doc.get("gamma_bound"), "gap": doc.get("gap"),
            "verified": doc["verification"]["verified"],
            "runs_wall_s": [round(t, 3) for t in times]}


def instructions(spec: Path, iterations: int, timeout: float = 3600.0) -> dict | None:
    """Instructions executed by `synth SPEC --quiet --no-bound` at ``iterations`` and at 0
    iterations, counted by valgrind's callgrind; None when valgrind is not installed.
    Raises RuntimeError when a run fails or valgrind prints no count."""
    vg = shutil.which("valgrind")
    if vg is None:
        return None

    def count(its: int) -> int:
        with tempfile.TemporaryDirectory() as d:
            cmd = [vg, "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
                   "-m", "mrdesign.cli", "synth", str(spec), "--quiet", "--no-bound",
                   "--iterations", str(its), "--out", str(Path(d) / "r")]
            # no BLAS thread pool (its spinning workers' instructions vary with timing) and
            # a fixed hash seed: three runs agree to 5e-5
            env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        m = re.search(r"Collected\s*:\s*(\d+)", p.stderr)
        if p.returncode not in (0, 1) or m is None:
            tail = p.stderr.strip().splitlines()[-1:] or [f"exit code {p.returncode}"]
            raise RuntimeError(f"callgrind run of {spec.name} failed: {tail[0]}")
        return int(m.group(1))

    base, full = count(0), count(iterations)
    return {"iterations": iterations, "instructions_0": base, "instructions": full,
            "per_iteration": (full - base) / max(iterations, 1)}


def instruction_line(r: dict) -> str:
    return (f"instructions (callgrind), paper, {r['iterations']} iterations: "
            f"{r['instructions'] / 1e9:.3f} G; {r['instructions_0'] / 1e9:.3f} G at 0 "
            f"iterations; {r['per_iteration'] / 1e6:.1f} M per iteration")


#: the speed targets: (case, wall s, peak RSS MiB or None, iterations it is stated for);
#: the real-plants issue's, m60-n6's memory from before it
TARGETS = [("paper, with bound", 3.0, None, 60), ("m60-n6", 36.0, 1536.0, 60),
           ("n=12 M=12, 60 it", 120.0, None, 60), ("n=20 M=12, 60 it", 600.0, 4096.0, 60),
           ("chain20, 60 it", 120.0, 4096.0, 60)]


def target_lines(rows) -> list[str]:
    """One line per target whose case ran with the iterations it is stated for."""
    out = []
    for case, wall, rss, its in TARGETS:
        r = next((r for r in rows if r["case"] == case), None)
        if r is not None and r.get("status") in ("timeout", "failed"):
            out.append(f"target {case}: {r['status']}: NOT met")
            continue
        if r is None or r["iterations"] != its:
            continue
        ok = r["wall_s"] <= wall and (rss is None or r["peak_rss_mib"] <= rss)
        mem = "" if rss is None else f", {r['peak_rss_mib']:.0f} MiB (≤ {rss:.0f})"
        out.append(f"target {case}: {r['wall_s']:.2f} s (≤ {wall:g}){mem}: "
                   f"{'met' if ok else 'NOT met'}")
    return out


def machine() -> dict:
    """What the results were measured on: CPU model, cores, Python, the barrier kernel."""
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = os.cpu_count() or 1
    return {"cpu": cpu, "cores": cores, "python": platform.python_version(),
            "description": f"{cpu}, {cores} cores"}


def machine_id(m: dict) -> str:
    """A file name for a machine: its CPU model and cores, lower case, dashes."""
    slug = re.sub(r"[^a-z0-9]+", "-", m["cpu"].lower()).strip("-")
    return f"{slug}-{m['cores']}cores"


def write_results(kind: str, rows: list[dict], out: str = "", **extra) -> Path:
    """bench/results/KIND-MACHINE.json (or ``out``): the date, the commit, the machine, the
    rows and ``extra``; printed and returned."""
    m = machine()
    doc = {"date": time.strftime("%Y-%m-%d"), "commit": commit(), "machine": m, "rows": rows,
           **extra}
    path = Path(out) if out else BENCH / "results" / f"{kind}-{machine_id(m)}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"(wrote {path})")
    return path


def commit() -> str | None:
    try:
        p = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                           text=True, cwd=ROOT, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout.strip() or None


def _with_starts(spec: Path, starts: int, folder: Path) -> Path:
    """A copy of ``spec`` in ``folder`` with design.starts = ``starts``."""
    import yaml

    data = yaml.safe_load(spec.read_text())
    data.setdefault("design", {})["starts"] = starts
    out = folder / spec.name
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def corpus(iterations: int | None, timeout: float, only: str = "",
           starts: int | None = None) -> list[dict]:
    """Every plant of bench/plants/ (bench/plants/build.py makes them from bench/models/),
    designed with the optimality bound, once each: the corpus table. ``starts`` overrides
    the specs' design.starts."""
    head = (f"{'plant':8} {'n':>3} {'m':>2} {'q':>2} {'M':>3} {'iter':>5} {'wall s':>8} "
            f"{'gamma':>11} {'gamma*':>11} {'gap':>8} {'status':>13} {'verified':>8}")
    print(head, flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec in sorted((BENCH / "plants").glob("*.yaml")):
            if only not in spec.stem:
                continue
            path = spec if starts is None else _with_starts(spec, starts, Path(tmp))
            r = {"case": spec.stem, **run_case(path, iterations, 1, timeout, bound=True)}
            rows.append(r)
            if r["status"] in ("timeout", "failed"):
                print(f"{spec.stem:8} {r['status']} after {r['wall_s']:.1f} s "
                      f"{r.get('error', '')}", flush=True)
                continue
            def f(v, fmt):
                return "—" if v is None else format(v, fmt)
            print(f"{spec.stem:8} {r['n']:>3} {r['m']:>2} {r['q']:>2} {r['M']:>3} "
                  f"{r['iterations']:>5} {r['wall_s']:>8.1f} {r['gamma']:>11.5g} "
                  f"{f(r['gamma_bound'], '>11.5g')} {f(r['gap'], '>8.4f')} {r['status']:>13} "
                  f"{'yes' if r['verified'] else 'NO':>8}", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs of each paper case (median; the others run once) [5]")
    ap.add_argument("--full", action="store_true", help="60 iterations for every case, and "
                    "the cyclic formulation (slow: hours)")
    ap.add_argument("--sweep-iterations", type=int, default=2,
                    help="iterations per sweep case, s/iteration is reported [2]")
    ap.add_argument("--m60-iterations", type=int, default=None,
                    help="iterations of the m60-n6 case (its target is for the spec's 60, "
                    "about a minute) [60]")
    ap.add_argument("--case-timeout", type=float, default=900.0,
                    help="seconds after which a run is killed and its case reported as timed "
                    "out [900]")
    ap.add_argument("--only", default="", help="run only the cases whose name contains this")
    ap.add_argument("--out", default="", help="results file [bench/results/MACHINE.json]")
    ap.add_argument("--corpus", action="store_true", help="the real-plant corpus "
                    "(bench/plants/) instead of the table: each plant designed with its bound")
    ap.add_argument("--corpus-iterations", type=int, default=None,
                    help="iterations of each corpus design [the specs' 60]")
    ap.add_argument("--corpus-starts", type=int, default=None,
                    help="design.starts of each corpus design, written to "
                    "bench/results/corpus-startsK-MACHINE.json [the specs' 1]")
    ap.add_argument("--instructions", type=int, default=0, metavar="N",
                    help="also count the paper's instructions at N iterations and at 0 with "
                    "valgrind's callgrind (repeatable whatever the host does; ~2 minutes for "
                    "N = 20) [0: off]")
    args = ap.parse_args()
    if args.corpus:
        k = args.corpus_starts
        rows = corpus(args.corpus_iterations, args.case_timeout, args.only, k)
        m = machine()
        doc = {"date": time.strftime("%Y-%m-%d"), "commit": commit(), "machine": m,
               "iterations": args.corpus_iterations, "starts": k, "rows": rows}
        name = f"corpus-{machine_id(m)}" if k is None else f"corpus-starts{k}-{machine_id(m)}"
        out = (Path(args.out) if args.out else None if args.only
               else BENCH / "results" / f"{name}.json")
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(doc, indent=2) + "\n")
            print(f"(wrote {out})")
        return
    sweep_it = None if args.full else args.sweep_iterations
    cases = [("paper, with bound", ROOT / "specs/paper.yaml", None, args.repeats),
             ("paper", ROOT / "specs/paper.yaml", None, args.repeats),
             ("paper, rtol 1e-3", None, None, args.repeats),
             ("m60-n6", BENCH / "specs/m60-n6.yaml", args.m60_iterations, 1)]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = yaml.safe_load((ROOT / "specs/paper.yaml").read_text())
        data["design"]["rtol"] = 1e-3
        (tmp / "paper-rtol.yaml").write_text(yaml.safe_dump(data))
        cases[2] = ("paper, rtol 1e-3", tmp / "paper-rtol.yaml", None, args.repeats)
        for M in (6, 12, 24, 60, 120):
            (tmp / f"M{M}.yaml").write_text(yaml.safe_dump(random_spec(4, M, M)))
            cases.append((f"sweep n=4 M={M}", tmp / f"M{M}.yaml", sweep_it, 1))
        for n in (2, 4, 8, 12):
            (tmp / f"n{n}.yaml").write_text(yaml.safe_dump(random_spec(n, 12, 100 + n)))
            cases.append((f"sweep M=12 n={n}", tmp / f"n{n}.yaml", sweep_it, 1))
        # whole designs of the larger random plants (the sweep's n = 12 and 20 at M = 12): 60
        # iterations, the targets above; n = 20 (about a quarter of an hour) with --full
        for n in ((12, 20) if args.full else (12,)):
            (tmp / f"big{n}.yaml").write_text(yaml.safe_dump(random_spec(n, 12, 100 + n)))
            cases.append((f"n={n} M=12, 60 it", tmp / f"big{n}.yaml", 60, 1))
        # the paper's cyclic formulation against the periodic one on a case small enough for
        # every run (n = 2, M = 6: P̃ is 24x24); the paper's example in cyclic form is --full
        for form in ("periodic", "cyclic"):
            small = random_spec(2, 6, 106)
            small["design"] = {"formulation": form}
            (tmp / f"small-{form}.yaml").write_text(yaml.safe_dump(small))
            cases.append((f"n=2 M=6, {form}", tmp / f"small-{form}.yaml", 2, 1))
        if args.full:
            # a physical plant of 20 states (a spring-mass chain, continuous, 5 sensors at 5
            # rates, M = 12): the 20-40-state class whose target is 120 s
            cases.append(("chain20, 60 it", BENCH / "specs/chain20.yaml", 60, 1))
            data = yaml.safe_load((ROOT / "specs/paper.yaml").read_text())
            data["design"]["formulation"] = "cyclic"
            (tmp / "cyclic.yaml").write_text(yaml.safe_dump(data))
            cases.append(("paper, cyclic", tmp / "cyclic.yaml", 1, 1))
        head = (f"{'case':20} {'M':>4} {'n':>3} {'N_d':>4} {'form.':>9} {'iter':>5} "
                f"{'wall s':>8} {'s/iter':>7} {'gamma':>10} {'RSS MiB':>8}")
        print(head)
        rows = []
        for name, spec, its, reps in cases:
            if args.only not in name:
                continue
            r = {"case": name, **run_case(spec, its, reps, args.case_timeout,
                                          bound=name.endswith("with bound"))}
            rows.append(r)
            if r["status"] == "timeout":
                print(f"{name:20} timed out after {args.case_timeout:.0f} s", flush=True)
                continue
            if r["status"] == "failed":
                print(f"{name:20} failed after {r['wall_s']:.2f} s: {r['error']}", flush=True)
                continue
            print(f"{name:20} {r['M']:>4} {r['n']:>3} {r['N_d']:>4} {r['formulation']:>9} "
                  f"{r['iterations']:>5} {r['wall_s']:>8.2f} {r['s_per_iteration']:>7.3f} "
                  f"{r['gamma']:>10.4f} {r['peak_rss_mib']:>8.0f}", flush=True)
    if args.instructions > 0:
        ins = instructions(ROOT / "specs/paper.yaml", args.instructions)
        if ins is None:
            print("instructions: valgrind is not installed", flush=True)
        else:
            rows.append({"case": "paper, instructions", "status": "instructions", **ins})
            print(instruction_line(ins), flush=True)
    m = machine()
    kernels = sorted({r["kernel"] for r in rows if "kernel" in r})
    m["kernel"] = ", ".join(kernels) or "-"
    doc = {"date": time.strftime("%Y-%m-%d"), "commit": commit(), "machine": m,
           "repeats": args.repeats, "full": args.full, "rows": rows}
    # a partial run (--only) is not the machine's table: written only where --out says
    out = (Path(args.out) if args.out else None if args.only
           else BENCH / "results" / f"{machine_id(m)}.json")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(doc, indent=2) + "\n")
    shown = "no results file (--only)" if out is None else f"wrote {out}"
    print(f"(median of {args.repeats} runs for the paper cases; barrier kernel: "
          f"{m['kernel']}; {shown})")
    for line in target_lines(rows):
        print(line)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    done = [r for r in rows if r["status"] not in ("timeout", "failed")]
    sm = [r for r in done if r["case"].startswith("sweep n=4")]
    sn = [r for r in done if r["case"].startswith("sweep M=12")]
    a.plot([r["M"] for r in sm], [r["s_per_iteration"] for r in sm], "o-")
    a.set_xlabel("M (n = 4)")
    a.set_ylabel("s per iteration")
    b.plot([r["n"] for r in sn], [r["s_per_iteration"] for r in sn], "o-")
    b.set_xlabel("n (M = 12)")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    fig.suptitle("Algorithm 1, periodic form: time per iteration")
    fig.tight_layout()
    fig.savefig(BENCH / "scaling.png", dpi=110)


if __name__ == "__main__":
    main()
