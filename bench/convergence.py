"""How close Algorithm 1 gets to γ*, and how fast: γ after 10, 30 and 60 iterations, the gap
γ/γ* of one start and of two starts (``design.starts: 2``), and their times.

    make bench                              # runs this after bench/run.py
    .venv/bin/python bench/convergence.py [--only NAME]

Problems: the paper's example with the zero and the hold input models and with z = y
(specs/paper*.yaml), ten random 3-state plants with the hold input model (M = 6), and five
corpus plants (bench/plants/). Each is designed in this process with the library's defaults
(60 iterations) and the optimality bound computed beside it, as `mrdesign synth` does
(:func:`mrdesign.api.synthesize_with_bound`: with two starts, start 1 begins from the bound's
controller once the bound is there); γ* is the bound's attained value. The times include
the bound. The summary
also gives the machine's floor for the two-start time ratio (:func:`side_by_side`). The table
goes to stdout and, with the machine and the date, to bench/results/convergence-MACHINE.json;
docs/generate.py puts the newest into bench/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import statistics
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(BENCH))

from run import random_spec, write_results  # noqa: E402

#: the corpus plants of the table: the ones whose single-start gap was largest
CORPUS = ("ac1", "ac5", "ac11", "ac15", "ac17")


def problems():
    """(name, group, spec) of every problem of the table."""
    from mrdesign.spec import load_spec, spec_from_dict

    out = [(f"paper{s}", "paper", load_spec(ROOT / "specs" / f"paper{s}.yaml"))
           for s in ("", "-hold", "-output")]
    for seed in range(10):
        d = random_spec(3, 6, 1000 + seed)
        d.update(name=f"hold-{seed}", input_model="hold")
        out.append((d["name"], "random hold", spec_from_dict(d)))
    out += [(p, "corpus", load_spec(BENCH / "plants" / f"{p}.yaml")) for p in CORPUS]
    return out


def measure(spec) -> dict:
    """One problem, designed with its bound beside: one start and two starts at 60
    iterations."""
    from mrdesign import synthesize_with_bound

    row = {"gamma_bound": None}
    for starts in (1, 2):
        s = dataclasses.replace(spec, design=dataclasses.replace(spec.design, starts=starts,
                                                                 iterations=60))
        t0 = time.perf_counter()
        r, doc = synthesize_with_bound(s)
        key = f"starts{starts}"
        h = r.gamma_history
        g_star = doc.get("gamma_bound") if doc else None
        row["gamma_bound"] = row["gamma_bound"] or g_star
        row[key] = {"gamma": float(r.gamma), "time_s": time.perf_counter() - t0,
                    "verified": bool(r.ok), "status": r.status,
                    "gap": None if not g_star else float(r.gamma) / g_star,
                    "starts": [x["gamma"] for x in r.starts]}
        if starts == 1:
            row["gamma_at"] = {str(i): float(h[min(i, len(h) - 1)]) for i in (10, 30, 60)}
    return row


def _design(spec) -> float:
    """Seconds of one single-start design of ``spec`` (in a worker process)."""
    from mrdesign import synthesize

    t0 = time.perf_counter()
    synthesize(spec)
    return time.perf_counter() - t0


def side_by_side(repeats: int = 3) -> float:
    """The machine's floor for the time ratio of two starts: the median over ``repeats`` of
    the slower of two identical single-start designs of the paper's example run at once in
    two processes, over the same design run alone in one. Two starts on two cores cannot
    be faster than this (shared caches, memory bandwidth, a virtual machine's cores)."""
    from concurrent.futures import ProcessPoolExecutor

    from mrdesign.spec import load_spec

    spec = load_spec(ROOT / "specs" / "paper.yaml")
    ratios = []
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_design, [spec, spec]))          # both workers imported and warm
        for _ in range(repeats):
            alone = pool.submit(_design, spec).result()
            both = max(pool.map(_design, [spec, spec]))
            ratios.append(both / alone)
    return statistics.median(ratios)


def summary(rows: list[dict]) -> dict:
    """Median gaps per group, the worst corpus gap, the median time ratio of two starts."""
    out = {}
    for group in ("random hold", "corpus"):
        for k in (1, 2):
            gaps = [r[f"starts{k}"]["gap"] for r in rows
                    if r["group"] == group and r[f"starts{k}"]["gap"]]
            if gaps:
                out[f"{group} median gap, {k} start(s)"] = statistics.median(gaps)
                if group == "corpus":
                    out[f"corpus worst gap, {k} start(s)"] = max(gaps)
    ratios = [r["starts2"]["time_s"] / r["starts1"]["time_s"] for r in rows]
    out["time of 2 starts / 1 start, median"] = statistics.median(ratios)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help="only the problems whose name contains this")
    args = ap.parse_args()
    print(f"{'problem':10} {'γ10':>9} {'γ30':>9} {'γ60':>9} {'γ*':>9} {'gap':>7} {'s':>6} "
          f"{'2 starts':>9} {'gap':>7} {'s':>6}", flush=True)
    rows = []
    for name, group, spec in problems():
        if args.only not in name:
            continue
        r = {"problem": name, "group": group, **measure(spec)}
        rows.append(r)
        one, two, g = r["starts1"], r["starts2"], r["gamma_at"]

        def f(v, fmt):
            return "—" if v is None else format(v, fmt)
        print(f"{name:10} {g['10']:>9.5g} {g['30']:>9.5g} {g['60']:>9.5g} "
              f"{f(r['gamma_bound'], '>9.5g')} {f(one['gap'], '>7.4f')} {one['time_s']:>6.1f} "
              f"{two['gamma']:>9.5g} {f(two['gap'], '>7.4f')} {two['time_s']:>6.1f}", flush=True)
    summ = summary(rows)
    if not args.only:
        summ["two designs side by side / one alone, median (the machine's floor)"] = \
            side_by_side()
    for k, v in summ.items():
        print(f"{k}: {v:.4f}")
    if args.only:
        return
    write_results("convergence", rows, summary=summ)


if __name__ == "__main__":
    main()
