"""Result files (docs/spec.md): PREFIX.npz with exactly the contract's keys, PREFIX.json with the
scalars, histories, stability report, verification, solver statuses and timings.

Both are written atomically: each goes to a temporary file in the target directory and is
renamed over the target only when both are complete, so a failed or interrupted run leaves any
previous result with the same prefix intact and no partial file behind.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrdesign.version import __version__
from mrdesign.checks.verify import finite_or_none as _finite_or_none
from mrdesign.design.result import DesignResult
from mrdesign.errors import OutputError, ResultFileError
from mrdesign.plant.periodic import DesignPlant
from mrdesign.spec.model import default_states

#: the NPZ keys of docs/spec.md, in order
NPZ_KEYS = ("F", "L", "Ak", "Bk", "B2k", "Ck", "Dk", "E1k", "E2k", "S", "T", "gamma",
            "gamma_history", "spec_yaml", "sample_time")
#: written for a continuous-time plant: its A, B, B2 as given (Ak, Bk, B2k hold their
#: zero-order-hold discretisation)
CONTINUOUS_KEYS = ("A_cont", "B_cont", "B2_cont")
#: keys a reader does not require (files written before they existed)
OPTIONAL_KEYS = ("sample_time",)


def npz_arrays(result: DesignResult) -> dict[str, np.ndarray]:
    pl = result.plant
    return {
        "F": result.F, "L": result.L, "Ak": pl.Ak, "Bk": pl.Bk, "B2k": pl.B2k, "Ck": pl.Ck,
        "Dk": pl.Dk, "E1k": result.E1k, "E2k": result.E2k, "S": pl.S, "T": pl.T,
        "gamma": np.array(result.gamma), "gamma_history": np.asarray(result.gamma_history),
        "spec_yaml": np.array(result.spec.source_text),
        "sample_time": np.array(np.nan if result.spec.sample_time is None
                                else float(result.spec.sample_time)),
        **({} if result.spec.continuous is None else
           dict(zip(CONTINUOUS_KEYS, (np.asarray(X) for X in result.spec.continuous)))),
    }


def json_safe(obj):
    """The document with every non-finite float replaced by None (JSON has no inf or NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def model_dict(name: str, ver) -> dict:
    """One model of a family in the result JSON: its γ (certified, else the exact norm), the
    exact norm, verification, stability and certificate."""
    cert = ver.certificate
    return {"name": name,
            "gamma": _finite_or_none(cert.gamma if cert.valid else ver.lifted_hinf_norm),
            "lifted_hinf_norm": _finite_or_none(ver.lifted_hinf_norm), "verified": ver.ok,
            "stability": ver.stability.to_dict(), "certificate": cert.to_dict()}


def result_dict(result: DesignResult, files: dict[str, str] | None = None) -> dict:
    """The JSON document of a design (plain data; sorted keys when written)."""
    spec, pl, ver = result.spec, result.plant, result.verification
    return {
        "mrdesign_version": __version__,
        "spec": {"name": spec.name, "path": spec.path, "sha256": spec.sha256},
        "dimensions": {"n": spec.n, "m": pl.m, "q": pl.q, "m2": pl.m2, "q2": pl.q2,
                       "N_d": pl.N_d, "p": int(result.E1k.shape[1]), "M": pl.M},
        "M": pl.M,
        "input_model": spec.input_model,
        "sample_time": spec.sample_time,
        "plant": {"domain": spec.domain, "states": spec.design_states[:spec.n],
                  "state_units": list(spec.state_units or ("",) * spec.n),
                  "design_states": spec.design_states,
                  "continuous": None if spec.continuous is None else
                  dict(zip(("A", "B", "B2"), (np.asarray(X).tolist() for X in spec.continuous)))},
        "evaluation": spec.evaluation.preset or "matrices",
        "formulation": spec.design.formulation,
        "status": result.status,
        "stop_reason": result.stop_reason,
        "ok": result.ok,
        "gamma": _finite_or_none(result.gamma),
        "gamma_history": [float(g) for g in result.gamma_history],
        "iterations": result.iterations,
        "iterations_requested": (spec.design.iterations if result.iterations_requested is None
                                 else result.iterations_requested),
        "starts": {"requested": spec.design.starts, "kept": result.start,
                   "runs": result.starts} if result.starts else None,
        "initial_gains": {"from": result.initial, "observer_gamma": result.gamma_observer0,
                          "feedback_gamma": result.gamma_feedback0},
        "gamma_lmi_history": [_finite_or_none(g) for g in result.gamma_lmi_history],
        "lifted_hinf_norm": _finite_or_none(ver.lifted_hinf_norm),
        "verification": ver.to_dict(),
        "stability": ver.stability.to_dict(),
        "schedule": {
            "sensors": {name: [int(k) for k in np.flatnonzero(result.schedule.S[:, i])]
                        for i, name in enumerate(result.schedule.sensor_names)},
            "actuators": {name: [int(k) for k in np.flatnonzero(result.schedule.T[:, j])]
                          for j, name in enumerate(result.schedule.actuator_names)},
        },
        "solver": {"name": spec.design.solver, "statuses": result.solver_statuses,
                   "problem1_status_history": result.problem1_status,
                   "methods": result.methods,
                   "barrier_kernel": result.barrier_kernel,
                   "retries": result.retries},
        "timings": {k: round(v, 6) for k, v in result.timings.items()},
        "models": [model_dict(m.name, m.verification) for m in result.models] or None,
        "max_rho": None if result.rho_met is None else {
            "required": spec.design.max_rho, "rho": result.rho, "met": result.rho_met},
        "worst_model": result.worst_model,
        "files": files or {},
    }


def _tmp_in(directory: Path, name: str) -> str:
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are ordinary files
    return tmp


def write_atomic(payloads: dict[Path, bytes]) -> None:
    """Write several files so that each is either the old one or the complete new one;
    :class:`mrdesign.errors.OutputError` (one line) when a place cannot be written."""
    tmps: dict[Path, str] = {}
    path = None
    try:
        for path, data in payloads.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = _tmp_in(path.parent, path.name)
            tmps[path] = tmp
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        for path, tmp in tmps.items():
            os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        for tmp in tmps.values():
            if os.path.exists(tmp):
                os.unlink(tmp)


def output_prefix(out: str | Path | None, default: str | Path) -> Path:
    """The PREFIX of a command that writes several files (PREFIX.npz, PREFIX.json, ...):
    ``out``, or ``default`` when it is None; an existing folder or a name ending in a slash is
    the folder to write ``default``'s name into. ``-`` is refused (files, not a stream: the
    commands' ``--json`` prints the result). The place is checked before any work
    (:func:`check_writable`)."""
    if out is not None and str(out) == "-":
        raise OutputError("--out -: this command writes files (PREFIX.npz, PREFIX.json); "
                          "give a PREFIX, and --json to print the result on stdout")
    if out is None:
        p = Path(default)
    elif str(out).endswith(("/", os.sep)) or Path(out).is_dir():
        p = Path(out) / Path(default).name
    else:
        p = Path(out)
    check_writable(p)
    return p


def check_writable(path: str | Path) -> None:
    """OutputError unless files can be created beside ``path``: its folder, or the nearest
    folder above it that exists (the rest is made when writing), takes a new file."""
    folder = Path(path).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{path}: cannot write ({folder} is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".mrdesign-probe-")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def output_paths(prefix: str | Path) -> tuple[Path, Path]:
    p = Path(prefix)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


def write_design(result: DesignResult, prefix: str | Path,
                 bound: dict | None = None) -> tuple[Path, Path, dict]:
    """Write PREFIX.npz and PREFIX.json atomically; returns their paths and the JSON document.
    ``bound`` (from :func:`mrdesign.design.bound.bound_summary`) adds gamma_bound and gap."""
    npz_path, json_path = output_paths(prefix)
    buf = io.BytesIO()
    np.savez(buf, **npz_arrays(result))
    doc = result_dict(result, files={"npz": str(npz_path), "json": str(json_path)})
    if bound is not None:
        doc["bound"] = bound
        doc["gamma_bound"] = bound.get("gamma_bound")
        doc["gap"] = bound.get("gap")
    doc = json_safe(doc)
    text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
    write_atomic({npz_path: buf.getvalue(), json_path: text.encode("utf-8")})
    return npz_path, json_path, doc


# --------------------------------------------------------------------------------------------
# reading a design back (``mrdesign analyze``)


@dataclass(frozen=True)
class LoadedDesign:
    """A design read from an NPZ: gains, the design plant and evaluation, and the rest."""

    path: str
    F: np.ndarray | None          # None for a controller file (from ``mrdesign bound``)
    L: np.ndarray | None
    plant: DesignPlant
    E1k: np.ndarray
    E2k: np.ndarray
    gamma: float
    gamma_history: np.ndarray
    spec_yaml: str
    controller: object | None = None   # mrdesign.lmi.bound.Controller for a controller file
    sample_time: float | None = None   # seconds per step, when the spec gives it


_CONTROLLER_NPZ_KEYS = ("Ac", "Bc", "Cc", "Dc", "Ak", "Bk", "B2k", "Ck", "Dk", "E1k", "E2k",
                        "S", "T", "gamma", "spec_yaml")


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            names = list(z.files)
            out = {}
            for key in names:
                try:
                    out[key] = z[key]
                except ValueError as exc:
                    if "allow_pickle" in str(exc) or "Object arrays" in str(exc):
                        raise ResultFileError(f"{path}: array {key!r} holds Python objects "
                                              "(refused: would need pickle)") from None
                    raise ResultFileError(f"{path}: array {key!r} is unreadable "
                                          f"({exc})") from None
                except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as exc:
                    raise ResultFileError(f"{path}: array {key!r} is truncated or corrupt "
                                          f"({type(exc).__name__})") from None
            return out
    except ResultFileError:
        raise
    except FileNotFoundError:
        raise ResultFileError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ResultFileError(f"{path}: is a directory, an NPZ file was expected") from None
    except (zipfile.BadZipFile, EOFError, ValueError, OSError) as exc:
        raise ResultFileError(f"{path}: not a readable NPZ file (truncated or corrupt: "
                              f"{type(exc).__name__})") from None


def load_design(path: str | Path) -> LoadedDesign:
    """Read and check a design NPZ (docs/spec.md keys; ``allow_pickle=False``).

    Raises ResultFileError with a one-line reason for an unreadable, truncated or inconsistent
    file: a missing key, an object or non-numeric array, a wrong shape, NaN/Inf, a 0/1
    schedule that is not 0/1.
    """
    p = Path(path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        raise ResultFileError(f"{p}: this is a spec, not a design; design it with "
                              f"mrdesign synth {p}")
    if p.suffix == ".json" and p.with_suffix(".npz").is_file():
        raise ResultFileError(f"{p}: this is a result's JSON summary; the design is "
                              f"{p.with_suffix('.npz')}")
    z = _read_npz(p)
    if "F" not in z and "Ac" not in z and {"k", "x", "u", "z"} <= set(z):
        raise ResultFileError(f"{p}: this is a simulation trace (mrdesign simulate), not a "
                              "design")
    is_controller = "Ac" in z and "F" not in z
    required = _CONTROLLER_NPZ_KEYS if is_controller else tuple(
        k for k in NPZ_KEYS if k not in OPTIONAL_KEYS)
    missing = [k for k in required if k not in z]
    if missing:
        kind = "a controller NPZ" if is_controller else "a design NPZ"
        raise ResultFileError(f"{p}: missing key{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(missing)} ({kind} has {', '.join(required)})")
    numeric = [k for k in required if k != "spec_yaml"]
    for key in numeric:
        a = z[key]
        if a.dtype.kind not in "fiub":
            raise ResultFileError(f"{p}: {key} has dtype {a.dtype}, numbers expected")
        if not np.all(np.isfinite(a)):
            raise ResultFileError(f"{p}: {key} contains NaN or Inf")
    if z["spec_yaml"].dtype.kind != "U" or z["spec_yaml"].shape != ():
        raise ResultFileError(f"{p}: spec_yaml must be a string, got dtype "
                              f"{z['spec_yaml'].dtype} shape {z['spec_yaml'].shape}")
    Ak = z["Ak"].astype(float)
    if Ak.ndim != 3 or Ak.shape[1] != Ak.shape[2] or Ak.shape[0] < 1:
        raise ResultFileError(f"{p}: Ak has shape {Ak.shape}, (M, N_d, N_d) expected")
    M, N = Ak.shape[0], Ak.shape[1]
    m = z["Bk"].shape[2] if z["Bk"].ndim == 3 else -1
    q = z["Ck"].shape[1] if z["Ck"].ndim == 3 else -1
    m2 = z["B2k"].shape[2] if z["B2k"].ndim == 3 else -1
    q2 = z["Dk"].shape[2] if z["Dk"].ndim == 3 else -1
    pdim = z["E1k"].shape[1] if z["E1k"].ndim == 3 else -1
    expected = {"Bk": (M, N, m), "B2k": (M, N, m2),
                "Ck": (M, q, N), "Dk": (M, q, q2), "E1k": (M, pdim, 2 * N),
                "E2k": (M, pdim, m2 + q2), "S": (M, q), "T": (M, m), "gamma": ()}
    if is_controller:
        Nc = z["Ac"].shape[1] if z["Ac"].ndim == 3 else -1
        expected.update({"Ac": (M, Nc, Nc), "Bc": (M, Nc, q), "Cc": (M, m, Nc),
                         "Dc": (M, m, q)})
    else:
        expected.update({"F": (M, m, N), "L": (M, N, q)})
    for key, shape in expected.items():
        if z[key].shape != shape or min(shape, default=1) < 0:
            raise ResultFileError(f"{p}: {key} has shape {z[key].shape}, {shape} expected "
                                  f"(from Ak: M = {M}, N_d = {N})")
    if not is_controller and z["gamma_history"].ndim != 1:
        raise ResultFileError(f"{p}: gamma_history has shape {z['gamma_history'].shape}, "
                              "a vector expected")
    for key in ("S", "T"):
        if not np.isin(z[key], (0, 1)).all():
            raise ResultFileError(f"{p}: {key} must hold only 0 and 1")
    plant = DesignPlant(Ak=Ak, Bk=z["Bk"].astype(float), B2k=z["B2k"].astype(float),
                        Ck=z["Ck"].astype(float), Dk=z["Dk"].astype(float),
                        S=z["S"].astype(float), T=z["T"].astype(float), n=N)
    controller = None
    if is_controller:
        from mrdesign.lmi.bound import Controller
        controller = Controller(*(z[k].astype(float) for k in CONTROLLER_KEYS))
    return LoadedDesign(
        path=str(p), F=None if is_controller else z["F"].astype(float),
        L=None if is_controller else z["L"].astype(float), plant=plant,
        E1k=z["E1k"].astype(float), E2k=z["E2k"].astype(float), gamma=float(z["gamma"]),
        gamma_history=(np.array([float(z["gamma"])]) if is_controller
                       else z["gamma_history"].astype(float)),
        spec_yaml=str(z["spec_yaml"]), controller=controller,
        sample_time=_sample_time(z, p))


def _sample_time(z: dict, p: Path) -> float | None:
    """The NPZ's sample_time (NaN for none), or None when it has none."""
    if "sample_time" not in z:
        return None
    a = z["sample_time"]
    if a.shape != () or a.dtype.kind not in "fiu":
        raise ResultFileError(f"{p}: sample_time must be a number, got dtype {a.dtype} "
                              f"shape {a.shape}")
    h = float(a)
    if np.isnan(h):
        return None
    if not (np.isfinite(h) and h > 0):
        raise ResultFileError(f"{p}: sample_time must be positive seconds or NaN, got {h}")
    return h


def _intersample_dict(trace, fine) -> dict:
    peak, t_peak = fine.peak()
    at_samples = float(np.linalg.norm(trace.z, axis=1).max()) if len(trace.z) else 0.0
    return {"substeps": fine.substeps, "z_peak": peak, "t_peak": t_peak,
            "z_peak_at_samples": at_samples}


def write_trace(trace, prefix: str | Path, spec, as_csv: bool = False,
                extra: dict | None = None, fine=None) -> tuple[Path, Path, dict]:
    """A simulation trace as PREFIX.npz (or PREFIX.csv) and a summary PREFIX.json, atomically.
    ``fine`` (:class:`mrdesign.simulation.Intersample`): the plant between the samples, as
    ``t_fine``, ``x_fine``, ``z_fine`` in the NPZ and its peak in the JSON."""
    p = Path(prefix)
    if p.suffix in (".npz", ".csv", ".json"):
        p = p.with_suffix("")
    data_path = p.with_name(p.name + (".csv" if as_csv else ".npz"))
    json_path = p.with_name(p.name + ".json")
    arrays = trace.arrays()
    h = spec.sample_time
    if h is not None:
        arrays = {"t": arrays["k"] * h, **arrays}      # seconds, when the spec gives them
    if as_csv:
        def named(key, stem):
            return [f"{stem}{i + 1}" for i in range(arrays[key].shape[1])]

        def by_state(key, stem):          # x_angle, xhat_angle ... when the states are named
            if tuple(spec.states) == default_states(spec.n):
                return named(key, stem)
            return [f"{stem}_{s}" for s in spec.design_states[:arrays[key].shape[1]]]

        cols = (["t"] * (h is not None) + ["k"] + by_state("x", "x") + by_state("xhat", "xhat")
                + by_state("e", "e") + named("xc", "xc")
                + [f"u_{c.name}" for c in spec.actuators] + [f"y_{c.name}" for c in spec.sensors]
                + named("dv", "dv") + named("dw", "dw") + named("z", "z"))
        table = np.column_stack([arrays[k] for k in ("t", "k") if k in arrays]
                                + [arrays[k] for k in ("x", "xhat", "e", "xc", "u", "y", "dv",
                                                       "dw", "z")])
        buf = io.StringIO()
        np.savetxt(buf, table, delimiter=",", header=",".join(cols), comments="", fmt="%.12g")
        payload = buf.getvalue().encode("utf-8")
    else:
        b = io.BytesIO()
        if fine is not None:
            arrays = {**arrays, "t_fine": fine.t, "x_fine": fine.x, "z_fine": fine.z}
        np.savez(b, **arrays)
        payload = b.getvalue()
    doc = {"mrdesign_version": __version__, "spec": spec.name, "steps": int(len(trace.k)),
           "seed": trace.seed, "gsim": trace.gsim, "sample_time": h,
           "states": spec.design_states, "state_units": list(spec.state_units or ("",) * spec.n),
           "x0": trace.x[0, :spec.n].tolist(),
           "xhat0": trace.xhat[0].tolist() if trace.xhat.shape[1] else None,
           "simulation": {"noise_off_after": spec.simulation.noise_off_after,
                          "process_noise_std": spec.simulation.process_noise_std,
                          "measurement_noise_std": spec.simulation.measurement_noise_std},
           "intersample": None if fine is None else _intersample_dict(trace, fine),
           "files": {"trace": str(data_path), "json": str(json_path)}, **(extra or {})}
    doc = json_safe(doc)
    text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
    write_atomic({data_path: payload, json_path: text.encode("utf-8")})
    return data_path, json_path, doc


CONTROLLER_KEYS = ("Ac", "Bc", "Cc", "Dc")


def write_controller(controller, plant, E1k, E2k, gamma_bound: float, spec_yaml: str,
                     prefix: str | Path, doc: dict) -> tuple[Path, Path]:
    """The bound's controller as PREFIX.npz (Ac, Bc, Cc, Dc of shape (M, ·, ·) with the design
    plant, so that ``mrdesign analyze`` can check it) and PREFIX.json, atomically."""
    npz_path, json_path = output_paths(prefix)
    arrays = {"Ac": controller.Ac, "Bc": controller.Bc, "Cc": controller.Cc,
              "Dc": controller.Dc, "Ak": plant.Ak, "Bk": plant.Bk, "B2k": plant.B2k,
              "Ck": plant.Ck, "Dk": plant.Dk, "E1k": E1k, "E2k": E2k, "S": plant.S,
              "T": plant.T, "gamma": np.array(gamma_bound), "spec_yaml": np.array(spec_yaml)}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    text = json.dumps(json_safe({**doc, "files": {"npz": str(npz_path),
                                                   "json": str(json_path)}}),
                      indent=2, sort_keys=True, allow_nan=False) + "\n"
    write_atomic({npz_path: buf.getvalue(), json_path: text.encode("utf-8")})
    return npz_path, json_path


def controller_of(d: LoadedDesign):
    """The periodic controller (Ac, Bc, Cc, Dc) of a design: observer-based or from a file."""
    from mrdesign.lmi.bound import Controller

    if d.controller is not None:
        return d.controller
    p = d.plant
    Ac = p.Ak - p.Bk @ d.F - d.L @ p.Ck
    return Controller(Ac=Ac, Bc=d.L.copy(), Cc=-d.F, Dc=np.zeros((p.M, p.m, p.q)))


def closed_loop_of(d: LoadedDesign):
    """The periodic closed loop (Acl_k, Bcl_k, Ccl_k, Dcl_k) from d = [dv; dw] to z."""
    from mrdesign.lmi.bound import BoundLMI
    from mrdesign.plant.periodic import closed_loop

    if d.controller is not None:
        return BoundLMI(d.plant, d.E1k, d.E2k).closed_loop(d.controller)
    Acl, Bcl = closed_loop(d.plant, d.F, d.L)
    return Acl, Bcl, d.E1k, d.E2k
