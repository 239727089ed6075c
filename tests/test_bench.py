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
    lines = bench_run.target_lines([_row("paper, with bound", 2.9), _row("m60-n6", 37.0)])
    assert lines == ["target paper, with bound: 2.90 s (≤ 3): met",
                     "target m60-n6: 37.00 s (≤ 36), 100 MiB (≤ 1536): NOT met"]
    # memory counts too; a case run with other iterations is not judged; one that timed out
    # or failed is not met
    assert bench_run.target_lines([_row("m60-n6", 30.0, rss=2000.0)])[0].endswith("NOT met")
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


def test_instruction_counts_are_read_from_callgrind(tmp_path, monkeypatch):
    """`--instructions N`: the count of valgrind's summary line at N and at 0 iterations
    (a stand-in valgrind that prints 1000 + 100·iterations), and None without valgrind."""
    fake = tmp_path / "valgrind"
    fake.write_text('#!/bin/sh\nits=x\nwhile [ $# -gt 0 ]; do\n'
                    '  if [ "$1" = "--iterations" ]; then its=$2; fi; shift\ndone\n'
                    'echo "==42== Collected : $((1000 + its * 100))" >&2\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path))
    r = bench_run.instructions(Path("specs/paper.yaml"), 20)
    assert r == {"iterations": 20, "instructions_0": 1000, "instructions": 3000,
                 "per_iteration": 100.0}
    assert bench_run.instruction_line(r).endswith("0.000 G at 0 iterations; 0.0 M per iteration")
    monkeypatch.setenv("PATH", str(tmp_path / "none"))
    assert bench_run.instructions(Path("specs/paper.yaml"), 20) is None
