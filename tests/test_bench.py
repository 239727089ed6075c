"""bench/run.py's target lines (the benchmark itself is not a test: timings never are)."""

import importlib.util
from pathlib import Path

spec = importlib.util.spec_from_file_location(
    "bench_run", Path(__file__).resolve().parents[1] / "bench" / "run.py")
bench_run = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_run)


def _row(case, wall, its=60, rss=100.0, status="completed"):
    return {"case": case, "wall_s": wall, "iterations": its, "peak_rss_mib": rss,
            "status": status}


def test_targets_are_judged_on_their_own_iterations():
    lines = bench_run.target_lines([_row("paper, with bound", 2.9), _row("m60-n6", 61.0)])
    assert lines == ["target paper, with bound: 2.90 s (≤ 3): met",
                     "target m60-n6: 61.00 s (≤ 60), 100 MiB (≤ 1536): NOT met"]
    # memory counts too; a case run with other iterations is not judged; one that timed out
    # or failed is not met
    assert bench_run.target_lines([_row("m60-n6", 50.0, rss=2000.0)])[0].endswith("NOT met")
    assert bench_run.target_lines([_row("m60-n6", 5.0, its=2)]) == []
    assert bench_run.target_lines([_row("paper, with bound", 1.0, status="timeout"),
                                   _row("m60-n6", 1.0, status="failed")]) == [
        "target paper, with bound: timeout: NOT met", "target m60-n6: failed: NOT met"]


def test_a_case_that_writes_no_result_is_reported_failed(tmp_path):
    """A synth run that ends without a result (here a spec error, exit 2) gives a failed
    row with synth's message, not a traceback of the benchmark."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant: {A: [[1.0]], B: 1, C: 1}\nsensors: [{period: 0}]\n"
                   "actuators: [{period: 1}]\n")
    r = bench_run.run_case(bad, 1, 1, 60.0)
    assert r["status"] == "failed" and "period" in r["error"] and r["iterations"] is None
