"""design.starts (several starts in parallel, the best verified kept) and design.iterations: auto."""

import dataclasses
import json

import numpy as np
import pytest

from mrdesign.design.algorithm import synthesize
from mrdesign.design.start import run_start, start_weights
from mrdesign.design.starts import best
from mrdesign.linalg.blas import one_blas_thread
from mrdesign.settings import DEFAULTS
from mrdesign.spec import load_spec

from tests.support import SPECS


def test_start_weights_are_ones_for_the_first_start_and_seeded_for_the_others():
    assert np.array_equal(start_weights(4, 0), np.ones(4))
    w1, w2 = start_weights(4, 1), start_weights(4, 2)
    assert np.all(w1 > 0) and not np.allclose(w1, 1) and not np.allclose(w1, w2)
    assert np.array_equal(w1, start_weights(4, 1))
    wide = start_weights(4, 1, DEFAULTS.replace(starts={"start_spread": 2.0}))
    assert np.allclose(np.log(wide), 2 * np.log(w1))


class _R:
    def __init__(self, gamma, ok):
        self.gamma, self.ok = gamma, ok


def test_the_lowest_verified_gamma_is_kept():
    assert best([(0, _R(3.0, True)), (1, _R(2.0, False)), (2, _R(2.5, True))]) == 2
    assert best([(0, _R(3.0, False)), (1, None), (2, _R(2.5, False))]) == 2
    assert best([(0, _R(3.0, True)), (1, None)]) == 0


def test_two_starts_keep_the_better_and_report_both(tmp_path):
    """specs/lateral.yaml (an L-1011 model, 2 starts), 20 iterations: each start's γ is the
    γ of that start run alone (start 1's initial gains from the optimality bound's
    controller), the kept design is the lower, and the JSON and the synth table carry both."""
    from typer.testing import CliRunner

    from mrdesign.cli import app

    two = load_spec(SPECS / "lateral.yaml")
    assert two.design.starts == 2
    r = synthesize(two, iterations=20)
    with one_blas_thread():         # as synthesis runs: other BLAS threads round otherwise
        alone = [run_start(two, iterations=20, settings=DEFAULTS, start=j) for j in (0, 1)]
    assert [s["start"] for s in r.starts] == [0, 1]
    assert [s["initial"] for s in r.starts] == ["theorems", "bound"]
    for s, a in zip(r.starts, alone):
        assert s["gamma"] == pytest.approx(a.gamma, rel=1e-9) and s["verified"] == a.ok
    assert alone[0].gamma != pytest.approx(alone[1].gamma, rel=1e-6)   # other paths
    k = int(np.argmin([a.gamma for a in alone]))
    assert r.start == k and r.gamma == pytest.approx(alone[k].gamma, rel=1e-9) and r.ok
    assert np.allclose(r.F, alone[k].F, rtol=0, atol=1e-12)

    text = (SPECS / "lateral.yaml").read_text().replace("iterations: 60", "iterations: 20")
    path = tmp_path / "two.yaml"
    path.write_text(text)
    res = CliRunner().invoke(app, ["synth", str(path), "--no-bound", "--out",
                                   str(tmp_path / "two")], env={"COLUMNS": "100"})
    assert res.exit_code == 0, res.output
    assert "starts" in res.output and f"kept start {k}" in res.output
    doc = json.loads((tmp_path / "two.json").read_text())
    assert doc["starts"]["requested"] == 2 and doc["starts"]["kept"] == k
    assert [x["gamma"] for x in doc["starts"]["runs"]] == pytest.approx(
        [a.gamma for a in alone], rel=1e-9)
    assert doc["initial_gains"]["from"] == alone[k].initial


def test_the_workers_of_a_finished_design_exit_on_their_own(monkeypatch):
    """When every start is done the start workers are shut down and exit by themselves:
    none is terminated (a terminated pool's semaphores are left to the interpreter's exit,
    where the resource tracker warns about them on stderr)."""
    import multiprocessing.process

    terminated = []
    real = multiprocessing.process.BaseProcess.terminate

    def terminate(self):
        terminated.append(self.pid)
        real(self)

    monkeypatch.setattr(multiprocessing.process.BaseProcess, "terminate", terminate)
    two = load_spec(SPECS / "lateral.yaml")
    r = synthesize(two, iterations=3)
    assert len(r.starts) == 2 and terminated == []
    assert multiprocessing.active_children() == []


def test_start_1_from_the_bound_reaches_near_it():
    """specs/lateral.yaml, 60 iterations: start 1, from the bound's controller written as
    observer-based, ends within 1e-3 of γ* (start 0, from the theorems, 1.5-3 % above it,
    by the CPU's rounding), and not below the SDP's value beyond its tolerance."""
    from mrdesign.design.bound import bound_summary

    spec = load_spec(SPECS / "lateral.yaml")
    r = run_start(spec, settings=DEFAULTS, start=1)
    assert r.initial == "bound" and r.ok
    doc, _ = bound_summary(r.plant, r.E1k, r.E2k)
    assert doc["reliable"]
    # γ* is the recovered controller's norm, and Algorithm 1 may end a little below it; the
    # SDP's value bounds every controller from below up to its margin (bound.rtol)
    assert doc["gamma_sdp"] * (1 - DEFAULTS.bound.rtol) <= r.gamma <= 1.001 * doc["gamma_bound"]


@pytest.mark.parametrize("case", ["z uses e", "bound_start off"])
def test_start_1_without_the_bound_is_the_weighted_theorems(paper_spec, case):
    """Where the bound does not apply (z depends on e) or settings.starts.bound_start is off, start 1
    is the theorems in start 1's weights."""
    import yaml

    from mrdesign.spec import spec_from_dict

    settings = DEFAULTS
    spec = paper_spec
    if case == "z uses e":
        data = yaml.safe_load(paper_spec.source_text)
        data["evaluation"] = {"E1": [[0, 0, 0, 1, 0, 0]]}
        spec = spec_from_dict(data)
    else:
        settings = DEFAULTS.replace(starts={"bound_start": False})
    r = run_start(spec, iterations=0, settings=settings, start=1)
    assert r.initial == "theorems"
    w = run_start(spec, iterations=0, settings=settings.replace(starts={"bound_start": False}), start=1)
    assert r.gamma_history[0] == w.gamma_history[0]


def test_one_start_is_the_single_design():
    spec = load_spec(SPECS / "lateral.yaml")
    spec = dataclasses.replace(spec, design=dataclasses.replace(spec.design, starts=1))
    r = synthesize(spec, iterations=5)
    assert r.starts == [] and r.start == 0


def test_iterations_auto_stops_at_the_first_flat_window(paper_spec):
    """design.iterations: auto on the paper: it stops at the first iteration i where γ fell
    by less than algorithm.auto_rtol over the last algorithm.auto_window iterations (checked on the history),
    status converged; with a cap of 5 it runs 5 and says γ was still falling."""
    spec = dataclasses.replace(paper_spec,
                               design=dataclasses.replace(paper_spec.design, iterations="auto"))
    r = synthesize(spec)
    h, w, tol = np.asarray(r.gamma_history), DEFAULTS.algorithm.auto_window, DEFAULTS.algorithm.auto_rtol
    flat = [i for i in range(w, len(h)) if h[i - w] - h[i] <= tol * h[i - w]]
    assert r.status == "converged" and "auto" in r.stop_reason
    assert flat and flat[0] == len(h) - 1 and r.iterations_requested == "auto" and r.ok
    capped = synthesize(spec, settings=DEFAULTS.replace(algorithm={"auto_max_iterations": 5}))
    assert capped.iterations == 5 and capped.status == "completed"
    assert "still falling" in capped.stop_reason


def test_iterations_auto_stops_within_auto_gap_of_the_bound(paper_spec):
    """design.iterations: auto with γ* known: it stops at the first iterate within algorithm.auto_gap
    of it (status converged, the reason names γ*), the same iterates as a fixed run; with
    γ* not known yet (None) it goes on."""
    plain = synthesize(paper_spec, iterations=5)
    h = plain.gamma_history
    star = h[3] / (1 + DEFAULTS.algorithm.auto_gap)        # iterate 3 is the first within the gap
    assert h[2] > star * (1 + DEFAULTS.algorithm.auto_gap)
    spec = dataclasses.replace(paper_spec,
                               design=dataclasses.replace(paper_spec.design, iterations="auto"))
    r = synthesize(spec, bound=lambda: star)
    assert r.status == "converged" and "optimality bound" in r.stop_reason
    assert r.gamma_history == h[:4] and r.ok
    later = synthesize(spec, bound=lambda: None,
                       settings=DEFAULTS.replace(algorithm={"auto_max_iterations": 5}))
    assert later.iterations == 5 and later.status == "completed"


def test_the_bound_is_used_once_it_is_known_and_reliable():
    from concurrent.futures import Future

    from mrdesign.api import _known

    def future(value=None, exc=None, done=True):
        f = Future()
        if done:
            f.set_exception(exc) if exc else f.set_result(value)
        return f
    assert _known(future({"gamma_bound": 2.5})) == 2.5
    assert _known(future(done=False)) is None
    assert _known(future({"gamma_bound": None, "reliable": False})) is None
    assert _known(future(exc=RuntimeError("solver"))) is None


@pytest.mark.parametrize("value, ok", [("auto", True), (12, True), ("often", False),
                                       (-1, False), (True, False)])
def test_iterations_accepts_a_count_or_auto(value, ok):
    from mrdesign.errors import SpecError
    from mrdesign.spec import spec_from_text

    text = (SPECS / "paper.yaml").read_text().replace("iterations: 60",
                                                      f"iterations: {json.dumps(value)}")
    if ok:
        assert spec_from_text(text).design.iterations == value
    else:
        with pytest.raises(SpecError, match="design.iterations"):
            spec_from_text(text)


def test_start_1_takes_the_bound_computed_beside_the_design(tmp_path):
    """mrdesign synth with the bound: start 1 starts from the bound solved in synth's own
    thread (not a second solve): the same design as start 1 given those gains, and the
    JSON's γ* is that bound's; given no gains, start 1 is the weighted theorems."""
    from mrdesign.api import synth_file
    from mrdesign.design.bound import bound, observer_starts
    from mrdesign.plant.periodic import plant_from_spec

    spec = load_spec(SPECS / "lateral.yaml")
    _, _, doc = synth_file(SPECS / "lateral.yaml", tmp_path / "lat", iterations=20)
    pl, _, E1k, E2k = plant_from_spec(spec)
    with one_blas_thread():         # as synth runs
        b = bound(pl, E1k, E2k)
        alone = run_start(spec, iterations=20, settings=DEFAULTS, start=1,
                          gains=observer_starts(pl, b))
    run1 = doc["starts"]["runs"][1]
    assert run1["initial"] == "bound" and alone.initial == "bound"
    assert run1["gamma"] == pytest.approx(alone.gamma, rel=1e-9)
    assert doc["gamma_bound"] == pytest.approx(b.lifted_hinf_norm, rel=1e-9)
    none = run_start(spec, iterations=0, settings=DEFAULTS, start=1, gains=None)
    assert none.initial == "theorems"


@pytest.mark.slow
def test_start_1_of_ac6_starts_at_the_bound_from_its_exact_reading():
    """Corpus ac6: the exact observer form of the bound's controller has |F| ~ 1e6, and its
    loop needs another form of the structured analysis than the first. Start 1 still starts
    there, at γ* (the recovered controller's exact norm), not at the storage reading (7 %
    above), and the analysis' γ of that start is within the analysis tolerance of γ*. The
    start solves the bound on the balanced plant it designs in: that SDP's optimal face is
    wide, and its controller differs from the one of the unscaled plant's solve (3.480588
    against 3.480526), so γ* is taken from the same solve."""
    from mrdesign.design.bound import bound
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.plant.scaling import plant_scaling, scale_plant
    from tests.support import ROOT

    spec = load_spec(ROOT / "bench" / "plants" / "ac6.yaml")
    pl, _, E1k, E2k = plant_from_spec(spec)
    pl_b, E1k_b = scale_plant(pl, E1k, plant_scaling(pl, E1k))
    b = bound(pl_b, E1k_b, E2k)
    r = run_start(spec, iterations=0, settings=DEFAULTS, start=1)
    assert r.initial == "bound"
    assert r.gamma_history[0] == pytest.approx(b.lifted_hinf_norm, rel=1e-6)
    assert r.gamma_lmi_history[0] == pytest.approx(r.gamma_history[0], rel=1e-3)
    assert r.ok


def test_the_starts_after_the_first_stop_when_gamma_no_longer_falls():
    """Start 2 of the paper (the theorems in other weights) stops within the spec's 60
    iterations at the first window of algorithm.auto_window iterations whose relative fall is below
    starts.start_rtol; with a tighter starts.start_rtol it runs on along the same path, with
    ``starts.flat_starts`` off to the end. Start 0 is not affected."""
    spec = load_spec(SPECS / "paper.yaml")
    s = DEFAULTS
    one = run_start(spec, iterations=60, settings=s, start=2)
    h, w = one.gamma_history, s.algorithm.auto_window
    assert one.status == "converged" and "a start after the first" in one.stop_reason
    assert w < len(h) - 1 < 60
    falls = [(h[i - w] - h[i]) / h[i - w] for i in range(w, len(h))]
    assert falls[-1] <= s.starts.start_rtol and all(f > s.starts.start_rtol for f in falls[:-1])
    tight = run_start(spec, iterations=60, settings=s.replace(starts={"start_rtol": s.starts.start_rtol / 100}), start=2)
    assert len(tight.gamma_history) > len(h) and tight.gamma_history[:len(h)] == h
    on = run_start(spec, iterations=60, settings=s.replace(starts={"flat_starts": False}), start=2)
    assert len(on.gamma_history) >= len(tight.gamma_history)
    assert on.gamma_history[:len(h)] == h
    first = run_start(spec, iterations=60, settings=s, start=0)
    assert "a start after the first" not in first.stop_reason
