"""`mrdesign export`: a design (or bound controller) NPZ for MATLAB, python-control, or JSON.

* ``mat``: a MATLAB file (scipy.io.savemat) with the periodic matrices as 3-D arrays in
  MATLAB's page convention, ``F(:,:,k+1)`` is F_k: F (m, N_d, M), L (N_d, q, M), the design
  plant Ak Bk B2k Ck Dk, E1k E2k, the schedules S (M, q) and T (M, m), gamma and
  gamma_history, the dimensions, the channel and state names (cell arrays ``sensors``,
  ``actuators``, ``states``: the design plant's N_d states) and the spec text.
* ``control``: the cyclic (LTI, docs/method.md §4) plant (u → y), controller (y → u, with
  python-control's sign: u = -K y), closed loop (d = [dv; dw] → z) and generalized plant
  ([dv; dw; u] → [z; y]), as state-space matrices with their signal names and the sample time
  in an NPZ (``plant_A`` ... ``controller_D``, no pickles); :func:`load_control` turns them into
  named ``control.StateSpace`` objects (:mod:`mrdesign.io.statespace`).
* ``json``: the gains, schedules, plant, γ and the channel and state names as plain nested
  lists, for other tools.
* ``c``, ``python``: the controller as code for the target (:mod:`mrdesign.io.codegen`).

The observer-based controller is x̂(k+1) = (A_k - B_k F_k - L_k C_k) x̂ + L_k y(k),
u(k) = -F_k x̂(k), i.e. (Ac_k, Bc_k, Cc_k, Dc_k) = (A_k - B_k F_k - L_k C_k, L_k, -F_k, 0) with
u = Cc x̂ + Dc y (the MATLAB and JSON exports); the python-control export negates Cc, Dc.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from mrdesign.version import __version__
from mrdesign.errors import ResultFileError, SpecError
from mrdesign.io.results import (LoadedDesign, closed_loop_of, controller_of, load_design,
    write_atomic)
from mrdesign.io.statespace import signal_names

FORMATS = ("mat", "json", "control", "c", "python")
SUFFIX = {"mat": ".mat", "json": ".gains.json", "control": ".control.npz", "c": "",
          "python": ""}


def _pages(X: np.ndarray) -> np.ndarray:
    """(M, r, c) → (r, c, M): MATLAB's X(:,:,k+1) is X_k."""
    return np.ascontiguousarray(np.moveaxis(np.asarray(X, dtype=float), 0, -1))


def _meta(d: LoadedDesign) -> dict:
    p = d.plant
    return {"M": p.M, "N_d": p.N_d, "n": p.n, "m": p.m, "q": p.q, "gamma": float(d.gamma),
            "kind": "controller" if d.controller is not None else "observer-based",
            **signal_names(d)}


def mat_bytes(d: LoadedDesign) -> bytes:
    import scipy.io

    p = d.plant
    out = {k: _pages(getattr(p, k)) for k in ("Ak", "Bk", "B2k", "Ck", "Dk")}
    out.update(E1k=_pages(d.E1k), E2k=_pages(d.E2k), S=p.S.astype(float), T=p.T.astype(float),
               gamma=float(d.gamma), gamma_history=np.atleast_2d(d.gamma_history),
               M=float(p.M), N_d=float(p.N_d), n=float(p.n), m=float(p.m), q=float(p.q),
               spec_yaml=d.spec_yaml, mrdesign_version=__version__,
               Ts=np.nan if d.sample_time is None else float(d.sample_time),
               **{k: np.array(v, dtype=object) for k, v in signal_names(d).items()})
    if d.controller is None:
        out.update(F=_pages(d.F), L=_pages(d.L))
    else:
        c = d.controller
        out.update(Ac=_pages(c.Ac), Bc=_pages(c.Bc), Cc=_pages(c.Cc), Dc=_pages(c.Dc))
    buf = io.BytesIO()
    scipy.io.savemat(buf, out, do_compression=True, oned_as="row")
    return buf.getvalue()


def cyclic_systems(d: LoadedDesign) -> dict[str, tuple[np.ndarray, ...]]:
    """The cyclic closed loop and controller as (A, B, C, D) matrix tuples."""
    from mrdesign.plant.cyclic import cyclic

    c = controller_of(d)
    return {"closed_loop": cyclic(*closed_loop_of(d)),
            "controller": cyclic(c.Ac, c.Bc, c.Cc, c.Dc)}


def control_bytes(d: LoadedDesign) -> bytes:
    from mrdesign.io.statespace import systems

    arrays = {}
    for name, sysd in systems(d).items():
        for letter in "ABCD":
            arrays[f"{name}_{letter}"] = sysd[letter]
        for kind in ("inputs", "outputs", "states"):
            if sysd.get(kind) is not None:
                arrays[f"{name}_{kind}"] = np.array(sysd[kind], dtype=str)
    arrays["gamma"] = np.array(float(d.gamma))
    arrays["M"] = np.array(d.plant.M)
    arrays["sample_time"] = np.array(np.nan if d.sample_time is None else d.sample_time)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def load_control(path: str | Path) -> dict:
    """The named ``control.StateSpace`` systems of an export: ``plant``, ``controller``
    (u = -K y: ``control.feedback(plant, controller)`` is the closed loop), ``closed_loop``
    and, when z does not depend on the estimation error, ``generalized_plant``; dt is the
    sample time (True when the spec gives none)."""
    from mrdesign.io.statespace import to_statespace

    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ResultFileError(f"{path}: file not found") from None
    except (OSError, ValueError) as exc:
        raise ResultFileError(f"{path}: not a readable NPZ ({type(exc).__name__})") from None
    with z:
        h = float(z["sample_time"]) if "sample_time" in z.files else float("nan")
        dt = True if np.isnan(h) else h
        names = sorted({f[:-2] for f in z.files if f.endswith("_A")})
        if not names:
            kind = ("a design file (F, L)" if {"F", "L"} <= set(z.files) else
                    "a controller file" if "Ac" in z.files else "no export")
            raise ResultFileError(f"{path}: {kind}, not an export of python-control systems; "
                                  "make one with mrdesign export DESIGN --to control")
        out = {}
        for name in names:
            data = {letter: z[f"{name}_{letter}"] for letter in "ABCD"}
            for kind in ("inputs", "outputs", "states"):
                key = f"{name}_{kind}"
                data[kind] = [str(s) for s in z[key]] if key in z.files else None
            if data["inputs"] is None:      # an export without names
                data["inputs"] = [f"u[{i}]" for i in range(data["B"].shape[1])]
                data["outputs"] = [f"y[{i}]" for i in range(data["C"].shape[0])]
            out[name] = to_statespace(data, dt)
        return out


def json_bytes(d: LoadedDesign) -> bytes:
    p = d.plant
    doc = {"format": "mrdesign-gains", "mrdesign_version": __version__, **_meta(d),
           "gamma_history": [float(g) for g in d.gamma_history],
           "layout": "X[k][i][j] is entry (i, j) of X_k, k = 0 .. M-1",
           "S": p.S.astype(int).tolist(), "T": p.T.astype(int).tolist(),
           "plant": {k: getattr(p, k).tolist() for k in ("Ak", "Bk", "B2k", "Ck", "Dk")},
           "E1k": d.E1k.tolist(), "E2k": d.E2k.tolist(), "spec_yaml": d.spec_yaml}
    if d.controller is None:
        doc.update(F=d.F.tolist(), L=d.L.tolist())
    else:
        c = d.controller
        doc["controller"] = {"Ac": c.Ac.tolist(), "Bc": c.Bc.tolist(), "Cc": c.Cc.tolist(),
                             "Dc": c.Dc.tolist()}
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode("utf-8")


def default_path(npz: str | Path, fmt: str) -> Path:
    p = Path(npz)
    stem = p.name[:-4] if p.name.endswith(".npz") else p.name
    return p.with_name(stem + SUFFIX[fmt])


def export_bytes(npz: str | Path, fmt: str, out: str | Path | None = None) -> tuple[bytes, Path]:
    """A design or controller NPZ in ``fmt`` (one of :data:`FORMATS`): (the file's bytes,
    where it goes: ``out`` or the default next to the NPZ)."""
    if fmt not in FORMATS:
        raise SpecError([f"--to: expected one of {', '.join(FORMATS)}, got {fmt!r}"])
    if fmt in ("c", "python"):
        files = export_files(npz, fmt, out)
        if len(files) != 1:
            raise SpecError([f"--to {fmt} writes {len(files)} files; give --out DIR/NAME"])
        return next(iter(files.items()))[::-1]
    d = load_design(npz)
    data = {"mat": mat_bytes, "json": json_bytes, "control": control_bytes}[fmt](d)
    return data, Path(out) if out is not None else default_path(npz, fmt)


def export_files(npz: str | Path, fmt: str, out: str | Path | None = None) -> dict[Path, bytes]:
    """{path: bytes} of an export: one file, or for ``c`` NAME.h and NAME.c and for ``python``
    NAME.py (:mod:`mrdesign.io.codegen`; ``out`` DIR/NAME, default the NPZ's stem beside it)."""
    if fmt not in ("c", "python"):
        data, path = export_bytes(npz, fmt, out)
        return {path: data}
    from mrdesign.io.codegen import code_files

    d = load_design(npz)
    return code_files(d, fmt, out if out is not None else default_path(npz, fmt))


def export_file(npz: str | Path, fmt: str, out: str | Path | None = None) -> list[dict]:
    """Read a design or controller NPZ and write it in ``fmt`` (one of :data:`FORMATS`);
    what was written: [{"file", "bytes", "sha256"}]."""
    import hashlib

    files = export_files(npz, fmt, out)
    write_atomic(files)
    return [{"file": str(f), "bytes": len(b), "sha256": hashlib.sha256(b).hexdigest()}
            for f, b in files.items()]
