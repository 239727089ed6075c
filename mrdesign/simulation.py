"""Time-domain simulation of the multi-rate loop (docs/method.md §11, the paper's section VI).

The loop is run as it would run on hardware, one step at a time: a sensor's sample exists only
when the sensor is scheduled (NaN otherwise), the observer uses only the samples that exist,
and an actuator's applied value changes only when it is updated (to zero in between with the
``zero`` input model, held with ``hold``). Nothing here uses the closed-loop matrices of
docs/method.md §3, so the simulation is an independent check of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.plant.periodic import DesignPlant
from mrdesign.spec import SimulationOptions, Spec

TRACE_KEYS = ("k", "x", "xhat", "e", "xc", "u", "y", "dv", "dw", "z")


@dataclass(frozen=True)
class Trace:
    """One simulated run. Row k of each array is time k (k = 0 .. steps-1).

    An observer-based design fills ``xhat`` and ``e``; a general periodic controller (from
    ``mrdesign bound``) fills ``xc`` instead. The arrays that do not apply have no columns.
    """

    k: np.ndarray      # (steps,)
    x: np.ndarray      # (steps, N_d) design-plant state (x, and the held inputs for hold)
    xhat: np.ndarray   # (steps, N_d) observer state; (steps, 0) for a general controller
    e: np.ndarray      # (steps, N_d) x - xhat; (steps, 0) for a general controller
    xc: np.ndarray     # (steps, N_c) state of a general controller; (steps, 0) for an observer
    u: np.ndarray      # (steps, m) input applied to the plant
    y: np.ndarray      # (steps, q) sampled outputs, NaN where the sensor is not read
    dv: np.ndarray     # (steps, m2)
    dw: np.ndarray     # (steps, q2)
    z: np.ndarray      # (steps, p) evaluated signal
    seed: int

    @property
    def gsim(self) -> float:
        """‖z‖₂ / ‖d‖₂ over the horizon (the paper's Gsim); inf when d = 0 and z ≠ 0."""
        nd = float(np.sqrt(np.sum(self.dv ** 2) + np.sum(self.dw ** 2)))
        nz = float(np.linalg.norm(self.z))
        if nd == 0.0:
            return 0.0 if nz == 0.0 else float("inf")
        return nz / nd

    def arrays(self) -> dict[str, np.ndarray]:
        return {key: getattr(self, key) for key in TRACE_KEYS}


def noise(opts: SimulationOptions, steps: int, m2: int, q2: int, seed: int):
    """dv ~ N(0, σv²), dw ~ N(0, σw²) i.i.d., zero from k = noise_off_after on."""
    rng = np.random.default_rng(seed)
    dv = rng.normal(0.0, opts.process_noise_std, size=(steps, m2))
    dw = rng.normal(0.0, opts.measurement_noise_std, size=(steps, q2))
    dv[opts.noise_off_after:] = 0.0
    dw[opts.noise_off_after:] = 0.0
    return dv, dw


@dataclass(frozen=True)
class Law:
    """A control law to simulate on a design plant (with its evaluation E1k, E2k): the
    observer-based gains F, L, or a general periodic ``controller`` (Ac, Bc, Cc, Dc).
    :class:`mrdesign.design.result.DesignResult` and :class:`mrdesign.io.results.LoadedDesign`
    have the same attributes and simulate as they are."""

    plant: DesignPlant
    E1k: np.ndarray
    E2k: np.ndarray
    F: np.ndarray | None = None
    L: np.ndarray | None = None
    controller: object | None = None


def simulate(spec: Spec, law, *, steps: int | None = None, seed: int | None = None,
             x0=None, xhat0=None, dv: np.ndarray | None = None,
             dw: np.ndarray | None = None) -> Trace:
    """Run the loop for ``steps`` steps; defaults from the spec's ``simulation`` block.

    The physical plant is the spec's (A, B, B2, C, D). ``law`` (a :class:`Law`, a design
    result or a loaded design) gives the design plant, its evaluation and the control law.
    With gains, the observer runs on the design plant (A_k, B_k, C_k) with F_k, L_k and starts
    at ``xhat0``. With a controller (an object with Ac, Bc, Cc, Dc of shape (M, ·, ·)), the
    law is x_c(k+1) = Ac_k x_c + Bc_k y_s(k), u(k) = Cc_k x_c + Dc_k y_s(k) with x_c(0) = 0,
    where y_s is the sampled output with zeros where a sensor is not read (the design plant's
    C_k x + D_k w). ``dv``/``dw`` override the random noise.
    """
    plant, E1k, E2k = law.plant, law.E1k, law.E2k
    controller = getattr(law, "controller", None)
    F, L = law.F, law.L
    opts = spec.simulation
    steps = opts.steps if steps is None else int(steps)
    seed = opts.seed if seed is None else int(seed)
    A, B, B2, C, D = spec.A, spec.B, spec.B2, spec.C, spec.D
    n, m, q = spec.n, spec.m, spec.q
    N_d, M = plant.N_d, plant.M
    hold = spec.input_model == "hold"
    if dv is None or dw is None:
        dv_r, dw_r = noise(opts, steps, B2.shape[1], D.shape[1], seed)
        dv = dv_r if dv is None else dv
        dw = dw_r if dw is None else dw
    x = np.zeros(n) if x0 is None and opts.x0 is None else \
        np.asarray(opts.x0 if x0 is None else x0, dtype=float).copy()
    observer = controller is None
    xh = np.zeros(N_d if observer else 0)
    xc = np.zeros(0 if observer else controller.Ac.shape[1])
    xh0 = opts.xhat0 if xhat0 is None else xhat0
    if observer and xh0 is not None:
        xh0 = np.asarray(xh0, dtype=float)
        xh[:len(xh0)] = xh0
    C_phys = C if not hold else np.hstack([C, np.zeros((q, m))])
    held = np.zeros(m)                      # the last applied input (what the actuator holds)
    out = {key: [] for key in TRACE_KEYS if key not in ("k",)}
    for k in range(steps):
        kk = k % M
        s, t = plant.S[kk] > 0, plant.T[kk] > 0
        # what the sensors deliver: only scheduled samples exist
        y_full = C @ x + D @ dw[k]
        y = np.where(s, y_full, np.nan)
        y_s = np.where(s, y_full, 0.0)
        # the controller's command and what the actuators do with it
        if observer:
            u_cmd = -F[kk] @ xh
        else:
            u_cmd = controller.Cc[kk] @ xc + controller.Dc[kk] @ y_s
        applied = np.where(t, u_cmd, held if hold else 0.0)
        # design-plant state (for the hold model it carries the held inputs)
        xd = np.concatenate([x, held]) if hold else x.copy()
        e = xd - xh if observer else np.zeros(0)
        # a general controller has no estimate: its evaluation does not use e (E12 = 0)
        z = E1k[kk][:, :N_d] @ xd + E2k[kk] @ np.concatenate([dv[k], dw[k]])
        if observer:
            z = z + E1k[kk][:, N_d:] @ e
        for key, val in (("x", xd), ("xhat", xh.copy()), ("e", e), ("xc", xc.copy()),
                         ("u", applied), ("y", y), ("dv", dv[k]), ("dw", dw[k]), ("z", z)):
            out[key].append(val)
        if observer:
            # the innovation of the samples that exist, nothing for the others
            innovation = np.where(s, y_full - C_phys @ xh, 0.0)
            xh = plant.Ak[kk] @ xh + plant.Bk[kk] @ u_cmd + L[kk] @ innovation
        else:
            xc = controller.Ac[kk] @ xc + controller.Bc[kk] @ y_s
        # plant
        x = A @ x + B @ applied + B2 @ dv[k]
        held = applied
    arr = {key: np.asarray(v, dtype=float) for key, v in out.items()}
    return Trace(k=np.arange(steps), seed=seed, **arr)


@dataclass(frozen=True)
class Intersample:
    """A continuous plant's loop between the samples: each base step of h seconds cut into
    ``substeps`` (row i is time t[i]; the rows at t = k h are the sample instants)."""

    t: np.ndarray      # (steps·substeps,) seconds
    x: np.ndarray      # (steps·substeps, n) plant state
    z: np.ndarray      # (steps·substeps, p) evaluated signal
    substeps: int

    def peak(self) -> tuple[float, float]:
        """(the largest ‖z(t)‖₂ on the fine grid, its time)."""
        norms = np.linalg.norm(self.z, axis=1)
        i = int(np.argmax(norms)) if len(norms) else 0
        return (float(norms[i]), float(self.t[i])) if len(norms) else (0.0, 0.0)


def between_samples(spec: Spec, law, trace: Trace, substeps: int) -> Intersample | None:
    """The plant of a continuous spec (``plant.domain: continuous``) between the samples of
    ``trace``: over step k the input u(k) and the noise dv(k) are held (as the zero-order-hold
    discretisation assumes), so x(kh + τ) = e^{Aτ} x(k) + ∫_0^τ e^{As} ds (B u(k) + B2 dv(k)),
    exactly, at τ = j h / substeps. z(t) is the evaluation at x(t) with the estimate and the
    held inputs of step k. The sample instants are the trace's own rows. None for a discrete
    plant."""
    from mrdesign.spec.continuous import zero_order_hold

    if spec.continuous is None or spec.sample_time is None:
        return None
    Ac, Bc, B2c = (np.asarray(X, dtype=float) for X in spec.continuous)
    h, n = float(spec.sample_time), spec.n
    steps, N_d, M = len(trace.k), law.plant.N_d, law.plant.M
    powers = [(np.eye(n), np.zeros((n, Bc.shape[1])), np.zeros((n, B2c.shape[1])))]
    for j in range(1, substeps):
        powers.append(zero_order_hold(Ac, Bc, B2c, h * j / substeps))
    x = np.empty((steps, substeps, n))
    x0, u, dv = trace.x[:, :n], trace.u, trace.dv
    for j, (Aj, Bj, B2j) in enumerate(powers):
        x[:, j] = x0 @ Aj.T + u @ Bj.T + dv @ B2j.T
    held = trace.x[:, n:]                                   # (hold) constant over a step
    xd = np.concatenate([x, np.broadcast_to(held[:, None, :], (steps, substeps, N_d - n))],
                        axis=2)
    kk = trace.k % M
    E1, E2 = law.E1k[kk], law.E2k[kk]                       # (steps, p, 2 N_d), (steps, p, nd)
    d = np.concatenate([trace.dv, trace.dw], axis=1)
    z = np.einsum("kpi,kji->kjp", E1[:, :, :N_d], xd) + np.einsum("kpi,ki->kp", E2, d)[:, None]
    if trace.xhat.shape[1]:
        e = xd - trace.xhat[:, None, :]
        z = z + np.einsum("kpi,kji->kjp", E1[:, :, N_d:], e)
    t = (trace.k[:, None] + np.arange(substeps)[None, :] / substeps) * h
    return Intersample(t=t.reshape(-1), x=x.reshape(-1, n), z=z.reshape(steps * substeps, -1),
                       substeps=substeps)
