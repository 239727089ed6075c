"""A design as python-control systems: the cyclic (LTI) plant, controller, generalized plant and
closed loop of ``mrdesign export --to control``, and the periodic system at each k.

The cyclic reformulation (docs/method.md §4) turns the M-periodic plant into one LTI system whose
signals are the cycled ones: input block k of ũ is u(k) at the steps k + jM, and so on. Names
follow that: ``u1[k=3]`` is actuator u1's value at step 3 of the period. The sampling time is the
spec's ``sample_time`` when it gives one (else ``dt=True``); one step of the cyclic system is one
step of the schedule.

Sign convention (python-control's): the controller is exported as K with **u = -K y**, so that
``control.feedback(plant, controller)`` (its default negative sign) is the design's closed
loop. For the observer-based design K = (A_k - B_k F_k - L_k C_k, L_k, F_k, 0) per k. The
generalized plant G (inputs [dv; dw; u], outputs [z; y]) closed with K by signal names is the
loop from noise to z, whose H∞ norm is the design's γ: :func:`noise_loop`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrdesign.errors import ResultFileError
from mrdesign.io.results import LoadedDesign
from mrdesign.plant.cyclic import cyclic


def signal_names(d: LoadedDesign) -> dict[str, list[str]]:
    """The names of a design's sensors, actuators and design-plant states (N_d of them: the
    plant's ``plant.states``, then the held inputs) from the stored spec; y1.., u1.., x1..
    when it has none."""
    from mrdesign.spec import spec_from_text

    try:
        s = spec_from_text(d.spec_yaml)
        names = {"sensors": [c.name for c in s.sensors],
                 "actuators": [c.name for c in s.actuators], "states": s.design_states}
        if len(names["states"]) == d.plant.N_d:
            return names
    except Exception:  # noqa: BLE001 - names are cosmetic
        pass
    return {"sensors": [f"y{i + 1}" for i in range(d.plant.q)],
            "actuators": [f"u{j + 1}" for j in range(d.plant.m)],
            "states": [f"x{i + 1}" for i in range(d.plant.N_d)]}


def _cycled(names: list[str], M: int) -> list[str]:
    return [f"{n}[k={k}]" for k in range(M) for n in names]


def systems(d: LoadedDesign) -> dict[str, dict]:
    """The cyclic systems of a design as plain data: for each of ``plant`` (u → y),
    ``controller`` (y → u, u = -K y), ``closed_loop`` (d = [dv; dw] → z) and, when z does
    not depend on the estimation error, ``generalized_plant`` ([dv; dw; u] → [z; y]): its
    A, B, C, D and the input, output and state names."""
    from mrdesign.io.results import closed_loop_of, controller_of

    p, M = d.plant, d.plant.M
    names = signal_names(d)
    sensors, actuators = names["sensors"], names["actuators"]
    N, m, q, m2, q2 = p.N_d, p.m, p.q, p.m2, p.q2
    pdim = d.E1k.shape[1]
    x = _cycled(names["states"], M)
    u, y = _cycled(actuators, M), _cycled(sensors, M)
    dv = [f"dv{i + 1}" for i in range(m2)]
    dw = [f"dw{i + 1}" for i in range(q2)]
    z = _cycled([f"z{i + 1}" for i in range(pdim)], M)
    c = controller_of(d)
    out = {
        "plant": dict(zip("ABCD", cyclic(p.Ak, p.Bk, p.Ck, np.zeros((M, q, m)))),
                      inputs=u, outputs=y, states=x),
        "controller": dict(zip("ABCD", cyclic(c.Ac, c.Bc, -c.Cc, -c.Dc)),
                           inputs=y, outputs=u,
                           states=_cycled([f"xc{i + 1}" for i in range(c.Ac.shape[1])], M)),
        "closed_loop": dict(zip("ABCD", cyclic(*closed_loop_of(d))),
                            inputs=_cycled(dv + dw, M), outputs=z, states=None),
    }
    if not np.any(d.E1k[:, :, N:]):                  # z = E11 x + E2 d: a plant signal
        Bg = np.concatenate([p.B2k, np.zeros((M, N, q2)), p.Bk], axis=2)
        Cg = np.concatenate([d.E1k[:, :, :N], p.Ck], axis=1)
        Dg = np.zeros((M, pdim + q, m2 + q2 + m))
        Dg[:, :pdim, :m2 + q2] = d.E2k
        Dg[:, pdim:, m2:m2 + q2] = p.Dk
        out["generalized_plant"] = dict(
            zip("ABCD", cyclic(p.Ak, Bg, Cg, Dg)),
            inputs=[f"{s}[k={k}]" for k in range(M) for s in dv + dw + actuators],
            outputs=[f"{s}[k={k}]" for k in range(M)
                     for s in [f"z{i + 1}" for i in range(pdim)] + sensors],
            states=x)
    return out


def to_statespace(data: dict, dt):
    """A ``control.StateSpace`` of one entry of :func:`systems`, with its names."""
    import control

    kw = {"inputs": list(data["inputs"]), "outputs": list(data["outputs"])}
    if data.get("states") is not None:
        kw["states"] = list(data["states"])
    return control.ss(data["A"], data["B"], data["C"], data["D"], dt, **kw)


def periodic_statespace(d: "LoadedDesign | str | Path") -> dict[str, list]:
    """The periodic design (a loaded design or its NPZ's path) as M python-control systems per
    part: ``plant`` (u → y) and ``controller`` (y → u, u = -K_k y) at each k = 0 .. M-1, each
    with dt the spec's sample time (or True). Step k maps the state at k to the state at
    k + 1."""
    import control

    from mrdesign.io.results import controller_of, load_design

    if isinstance(d, (str, Path)):
        d = load_design(d)
    elif not isinstance(d, LoadedDesign):
        raise ResultFileError(f"expected a design (its NPZ's path or a LoadedDesign), got "
                              f"{type(d).__name__}")

    p = d.plant
    dt = d.sample_time if d.sample_time is not None else True
    names = signal_names(d)
    sensors, actuators = names["sensors"], names["actuators"]
    c = controller_of(d)
    plant = [control.ss(p.Ak[k], p.Bk[k], p.Ck[k], np.zeros((p.q, p.m)), dt,
                        inputs=actuators, outputs=sensors, states=names["states"])
             for k in range(p.M)]
    ctrl = [control.ss(c.Ac[k], c.Bc[k], -c.Cc[k], -c.Dc[k], dt, inputs=sensors,
                       outputs=actuators) for k in range(p.M)]
    return {"plant": plant, "controller": ctrl}


def noise_loop(G, K):
    """The loop from d = [dv; dw] to z of a generalized plant G closed by the controller K
    (u = -K y), connected by signal names with ``control.interconnect``."""
    import control

    Kp = control.ss(K.A, K.B, -K.C, -K.D, K.dt, inputs=list(K.input_labels),
                    outputs=list(K.output_labels))          # u = +Kp y for interconnect
    inputs = [n for n in G.input_labels if n.startswith(("dv", "dw"))]
    outputs = [n for n in G.output_labels if n.startswith("z")]
    return control.interconnect([G, Kp], inplist=inputs, outlist=outputs,
                                check_unused=False)
