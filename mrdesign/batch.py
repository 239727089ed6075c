"""``mrdesign batch``: a folder of specs designed in parallel, each checked against its
``expect`` block, with a summary JSON and a JUnit XML report for CI.

Each spec runs in a worker process: validate, synthesize (which verifies the design and
computes the optimality bound), analyze the written NPZ independently, check the
expectations. A spec is ``passed``, ``failed`` (the design failed or an expectation is not
met) or ``error`` (an invalid spec, or a worker that crashed); the others run on regardless.
"""

from __future__ import annotations

import os
import time
import traceback
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable

from mrdesign.errors import MrDesignError, SpecError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.linalg.blas import shared_threads
from mrdesign.cluster import ExecutorError, check_executor, dask_client


class BatchError(ExecutorError):
    """Bad batch options or an empty folder (exit 2)."""


def find_specs(folder: str | Path) -> list[Path]:
    """``*.yaml`` and ``*.yml`` under folder, recursively, sorted by relative path."""
    root = Path(folder)
    if not root.exists():
        raise BatchError(f"{root}: folder not found")
    if not root.is_dir():
        raise BatchError(f"{root}: not a folder")
    specs = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".yaml", ".yml"))
    if not specs:
        raise BatchError(f"{root}: no *.yaml or *.yml spec found (searched recursively)")
    return specs


def run_one(path: str, root: str, outdir: str, settings: Settings = DEFAULTS) -> dict:
    """One spec, start to end; never raises (an unexpected exception is an ``error``) but
    KeyboardInterrupt, when Ctrl-C stopped its design."""
    t0 = time.perf_counter()
    rel = str(Path(path).relative_to(root))
    rec: dict = {"spec": rel, "status": "error", "M": None, "gamma": None,
                 "lifted_hinf_norm": None, "gamma_bound": None, "gap": None, "stable": None,
                 "failed": [], "messages": [], "files": {}}
    try:
        from mrdesign.api import analyze_file, synth_file
        from mrdesign.checks.expect import check_expectations
        from mrdesign.spec import load_spec

        try:
            spec = load_spec(path)
        except SpecError as exc:
            rec["messages"] = [f"invalid spec: {p}" for p in exc.problems]
            return rec
        rec["M"] = spec.M
        prefix = Path(outdir) / Path(rel).with_suffix("")
        try:
            # one process per spec already: no pool inside
            spec, result, doc = synth_file(path, prefix, workers=1, settings=settings)
        except SpecError as exc:
            # bad input, as for synth (exit 2): an ill-posed schedule is the spec's error
            rec["messages"] = [f"invalid spec: {p}" for p in exc.problems]
            return rec
        except MrDesignError as exc:
            rec.update(status="failed", messages=[f"design failed: {exc}"])
            return rec
        if doc["status"] == "interrupted":
            # Ctrl-C reached the design, which kept its iterations (only in this process:
            # a worker ignores Ctrl-C and is stopped by the parent): the batch stops, and this
            # unfinished spec leaves nothing behind, as a stopped worker's does not
            for written in doc["files"].values():
                Path(written).unlink(missing_ok=True)
            raise KeyboardInterrupt
        rec["files"] = dict(doc["files"])
        rec.update(gamma=doc["gamma"], lifted_hinf_norm=doc["lifted_hinf_norm"],
                   gamma_bound=doc["gamma_bound"], gap=doc["gap"],
                   stable=doc["stability"]["stable"], iterations=doc["iterations"],
                   design_status=doc["status"])
        # from the file on disk
        _, report, _ = analyze_file(doc["files"]["npz"], rtol=settings.verify.lifted_rtol,
                                    settings=settings)
        rec["analyze_ok"] = report.ok
        failures, notes = check_expectations(spec.expect, doc)
        if not result.ok:
            failures.insert(0, "the design did not verify (see the JSON's verification)")
        if not spec.expect and not doc["stability"]["stable"]:
            failures.append("closed loop not stable")
        failures += [f"analyze: {p}" for p in report.problems]
        if doc["status"] != "completed":
            notes.append(f"Algorithm 1 {doc['status']}: {doc['stop_reason']}")
        rec["failed"] = failures
        rec["messages"] = failures + notes
        rec["status"] = "failed" if failures else "passed"
        return rec
    except Exception as exc:  # noqa: BLE001 - a crash is reported for this spec only
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        rec.update(status="error", messages=[f"worker crashed: {last}"])
        return rec
    finally:
        rec["time_s"] = round(time.perf_counter() - t0, 3)





def _worker_init() -> None:
    """A worker ignores Ctrl-C: the parent stops the batch and reports what finished."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _crashed(rel: str, exc: BaseException) -> dict:
    return {"spec": rel, "status": "error", "failed": [],
            "messages": [f"worker crashed: {type(exc).__name__}: {exc}"], "time_s": None}


def _run_dask(specs, rels, root, outdir, scheduler: str, on_result,
              settings: Settings = DEFAULTS) -> list[dict]:
    """Every spec as one task on an existing Dask cluster (dask.distributed)."""
    from distributed import as_completed as dask_completed

    client = dask_client(scheduler, settings)
    records = []
    try:
        futures = {client.submit(run_one, str(p), str(root), str(outdir), settings, pure=False,
                                 key=f"mrdesign-{r}-{time.time_ns()}"): r
                   for p, r in zip(specs, rels)}
        for fut in dask_completed(list(futures), loop=client.loop):
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker is this spec's error
                rec = _crashed(futures[fut], exc)
            records.append(rec)
            if on_result:
                on_result(rec)
    finally:
        client.close()
    return records


def run_batch(folder: str | Path, outdir: str | Path, jobs: int | None = None,
              on_result: Callable[[dict], None] | None = None,
              on_start: Callable[[list[str], int | None], None] | None = None,
              executor: str = "local", scheduler: str | None = None,
              settings: Settings = DEFAULTS) -> dict:
    """Run every spec under folder; returns the summary (records sorted by spec path).

    ``executor="local"`` runs ``jobs`` worker processes here; ``"dask"`` submits one task
    per spec to the Dask scheduler at ``scheduler`` (its workers must see the same files:
    the specs and ``outdir``; it gives up after ``settings.numerics.dask_connect_timeout``).
    ``on_start(rels, slots)`` gets the specs in the order they are handed to the workers and
    how many run at once (None for Dask, whose scheduler decides); ``on_result(record)`` is
    called as each one finishes."""
    check_executor(executor, scheduler)
    specs = find_specs(folder)
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise BatchError(f"--jobs must be at least 1, got {jobs}")
    root = Path(folder)
    rels = [str(p.relative_to(root)) for p in specs]
    outdir = Path(outdir).resolve() if executor == "dask" else outdir
    if executor == "dask":
        root = root.resolve()
        specs = [p.resolve() for p in specs]
    if on_start:
        on_start(rels, None if executor == "dask" else min(jobs, len(specs)))
    t0 = time.perf_counter()
    records: list[dict] = []
    interrupted = False
    if executor == "dask":
        records = _run_dask(specs, rels, root, outdir, scheduler, on_result, settings)
    elif jobs == 1:
        try:
            for p in specs:
                rec = run_one(str(p), str(root), str(outdir), settings)
                records.append(rec)
                if on_result:
                    on_result(rec)
        except KeyboardInterrupt:
            interrupted = True
    else:
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(specs)), initializer=_worker_init)
        settings = shared_threads(settings, min(jobs, len(specs)))
        try:
            futures = {pool.submit(run_one, str(p), str(root), str(outdir), settings): r
                       for p, r in zip(specs, rels)}
            for fut in as_completed(futures):
                try:
                    rec = fut.result()
                except (BrokenProcessPool, Exception) as exc:  # noqa: BLE001
                    rec = _crashed(futures[fut], exc)
                records.append(rec)
                if on_result:
                    on_result(rec)
        except KeyboardInterrupt:
            # Ctrl-C: the specs finished so far are the summary; the running ones are stopped
            interrupted = True
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
        else:
            pool.shutdown()
    records.sort(key=lambda r: r["spec"])
    counts = {s: sum(r["status"] == s for r in records) for s in ("passed", "failed", "error")}
    return {"folder": str(folder), "out": str(outdir), "jobs": jobs, "executor": executor,
            "specs": records, "interrupted": interrupted, "requested": len(specs),
            **counts, "total": len(records),
            "ok": counts["passed"] == len(records) and not interrupted,
            "wall_s": round(time.perf_counter() - t0, 3)}


def pending_states(rels: list[str], finished, slots: int | None) -> dict[str, str]:
    """What the specs without a result are doing: the local workers take them in order, so the
    first ``slots`` unfinished ones are running and the rest queued; on Dask all are submitted."""
    pending = [r for r in rels if r not in finished]
    if slots is None:
        return {r: "submitted" for r in pending}
    return {r: "running" if i < slots else "queued" for i, r in enumerate(pending)}


def junit_xml(summary: dict) -> bytes:
    """One testcase per spec; failures and errors carry their messages."""
    suite = ET.Element("testsuite", name="mrdesign.batch", tests=str(summary["total"]),
                       failures=str(summary["failed"]), errors=str(summary["error"]),
                       time=f"{summary['wall_s']:.3f}")
    for r in summary["specs"]:
        case = ET.SubElement(suite, "testcase", classname="mrdesign.batch", name=r["spec"],
                             time=f"{(r.get('time_s') or 0.0):.3f}")
        text = "\n".join(r["messages"])
        if r["status"] == "failed":
            ET.SubElement(case, "failure", message=(r["failed"] or r["messages"] or [""])[0],
                          type="ExpectationFailed").text = text
        elif r["status"] == "error":
            ET.SubElement(case, "error", message=(r["messages"] or [""])[0],
                          type="SpecError").text = text
        elif r["messages"]:
            ET.SubElement(case, "system-out").text = text
    ET.indent(suite)
    return ET.tostring(suite, encoding="utf-8", xml_declaration=True) + b"\n"
