"""python-control out: the exported cyclic plant and controller close with control.feedback's
default negative sign into the design's loop (its poles), the generalized plant closed by
names gives the design's exact norm, and the per-k systems are the periodic design."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.io.export import load_control
from mrdesign.io.results import load_design
from mrdesign.io.statespace import noise_loop, periodic_statespace
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop, monodromy
from tests.support import CART

control = pytest.importorskip("control")


@pytest.fixture(scope="module")
def cart(tmp_path_factory):
    d = tmp_path_factory.mktemp("cart")
    (d / "cart.yaml").write_text(yaml.safe_dump(CART))
    r = CliRunner().invoke(app, ["synth", str(d / "cart.yaml"), "--out", str(d / "cart"),
                                 "--no-bound", "--quiet"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["export", str(d / "cart.npz"), "--to", "control"])
    assert r.exit_code == 0, r.output
    return d / "cart.npz", load_control(d / "cart.control.npz")


def test_feedback_with_the_default_sign_is_the_designs_loop(cart):
    npz, s = cart
    P, K = s["plant"], s["controller"]
    assert P.dt == K.dt == 0.01 and list(P.input_labels)[:1] == ["motor[k=0]"]
    loop = control.feedback(P, K)                   # u = -K y
    d = load_design(npz)
    Acl, _ = closed_loop(d.plant, d.F, d.L)
    M = d.plant.M
    # the cyclic system's M-th power has each monodromy eigenvalue M times
    got = np.sort(np.abs(np.linalg.eigvals(np.linalg.matrix_power(loop.A, M))))
    want = np.sort(np.repeat(np.abs(np.linalg.eigvals(monodromy(Acl))), M))
    # the held inputs (input_model hold, the default of a continuous plant) give the loop
    # defective zero eigenvalues, computed as O(1e-9): an absolute tolerance for those
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)
    wrong = control.feedback(P, K, sign=1)          # the other sign is not the design
    assert not np.allclose(np.sort(np.abs(np.linalg.eigvals(
        np.linalg.matrix_power(wrong.A, M)))), want, rtol=1e-3)


def test_the_generalized_plant_closed_by_names_has_the_designs_norm(cart):
    npz, s = cart
    d = load_design(npz)
    Acl, Bcl = closed_loop(d.plant, d.F, d.L)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = noise_loop(s["generalized_plant"], s["controller"])
        norm = control.linfnorm(loop)[0]
    assert norm == pytest.approx(lifted_norm(Acl, Bcl, d.E1k, d.E2k), rel=1e-8)
    assert control.linfnorm(s["closed_loop"])[0] == pytest.approx(norm, rel=1e-8)


def test_per_k_systems_are_the_periodic_design(cart):
    npz, _ = cart
    d = load_design(npz)
    parts = periodic_statespace(d)
    assert len(parts["plant"]) == d.plant.M and parts["plant"][0].dt == 0.01
    for k, (P, K) in enumerate(zip(parts["plant"], parts["controller"])):
        np.testing.assert_array_equal(P.A, d.plant.Ak[k])
        np.testing.assert_allclose(K.C, d.F[k])     # u = -K y: the controller's C is +F_k
        np.testing.assert_allclose(K.A, d.plant.Ak[k] - d.plant.Bk[k] @ d.F[k]
                                   - d.L[k] @ d.plant.Ck[k])


def test_mat_export_carries_ts(cart, tmp_path):
    import scipy.io

    npz, _ = cart
    r = CliRunner().invoke(app, ["export", str(npz), "--to", "mat", "--out",
                                 str(tmp_path / "c.mat")])
    assert r.exit_code == 0, r.output
    assert scipy.io.loadmat(tmp_path / "c.mat")["Ts"].item() == 0.01


def test_round_trip_from_a_statespace(tmp_path):
    """StateSpace (continuous) → spec → design → export → control.feedback: the loop's poles
    are the design's, and the exported plant is the zero-order hold of the given system."""
    from mrdesign import spec_from_statespace, synthesize

    G = control.ss(CART["plant"]["A"], CART["plant"]["B"], CART["plant"]["C"], 0,
                   inputs=["motor"], outputs=["cam", "imu"])
    spec = spec_from_statespace(G, sensors=[{"rate_hz": 25}, {"rate_hz": 100}],
                                actuators=[{"period_s": 0.02}], sample_time=0.01,
                                design={"iterations": 3})
    r = synthesize(spec, save=tmp_path / "rt")
    assert r.ok
    res = CliRunner().invoke(app, ["export", str(tmp_path / "rt.npz"), "--to", "control"])
    assert res.exit_code == 0, res.output
    s = load_control(tmp_path / "rt.control.npz")
    Gd = control.c2d(G, 0.01)                         # python-control's own zero-order hold
    P, n, N = s["plant"], spec.n, spec.N_d          # N = n + m: the inputs are held
    np.testing.assert_allclose(P.A[N:N + n, :n], Gd.A, atol=1e-12)   # block (1, 0) of Ã: A_0
    loop = control.feedback(P, s["controller"])
    Acl, _ = closed_loop(r.plant, r.F, r.L)
    M = r.plant.M
    got = np.sort(np.abs(np.linalg.eigvals(np.linalg.matrix_power(loop.A, M))))
    want = np.sort(np.repeat(np.abs(np.linalg.eigvals(monodromy(Acl))), M))
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-12)


def test_the_wrong_object_or_file_is_an_mrdesign_error_naming_it(cart, tmp_path):
    """A design file given to load_control, a transfer function to spec_from_statespace and
    anything but a design to periodic_statespace: one MrDesignError that says what was given
    and what to do, not an empty result or an AttributeError. A design's path is read."""
    from mrdesign import spec_from_statespace
    from mrdesign.errors import MrDesignError, ResultFileError, SpecError

    npz, _ = cart
    with pytest.raises(ResultFileError, match="a design file.*export DESIGN --to control"):
        load_control(npz)
    with pytest.raises(ResultFileError, match="file not found"):
        load_control(tmp_path / "missing.npz")
    with pytest.raises(SpecError, match="TransferFunction.*control.ss"):
        spec_from_statespace(control.tf([1], [1, 2, 1]))
    with pytest.raises(MrDesignError, match="expected a design"):
        periodic_statespace(42)
    by_path = periodic_statespace(str(npz))
    np.testing.assert_array_equal(by_path["plant"][0].A, load_design(npz).plant.Ak[0])
