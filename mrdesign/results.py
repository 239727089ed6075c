"""Result files (SPEC.md): PREFIX.npz with exactly the contract's keys, PREFIX.json with the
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
from pathlib import Path

import numpy as np

from . import __version__
from .design import DesignResult

#: the NPZ keys of SPEC.md, in order
NPZ_KEYS = ("F", "L", "Ak", "Bk", "B2k", "Ck", "Dk", "E1k", "E2k", "S", "T", "gamma",
            "gamma_history", "spec_yaml")


def npz_arrays(result: DesignResult) -> dict[str, np.ndarray]:
    pl = result.plant
    return {
        "F": result.F, "L": result.L, "Ak": pl.Ak, "Bk": pl.Bk, "B2k": pl.B2k, "Ck": pl.Ck,
        "Dk": pl.Dk, "E1k": result.E1k, "E2k": result.E2k, "S": pl.S, "T": pl.T,
        "gamma": np.array(result.gamma), "gamma_history": np.asarray(result.gamma_history),
        "spec_yaml": np.array(result.spec.source_text),
    }


def _finite_or_none(x: float):
    x = float(x)
    return x if np.isfinite(x) else None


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
        "evaluation": spec.evaluation.preset or "matrices",
        "formulation": spec.design.formulation,
        "status": result.status,
        "stop_reason": result.stop_reason,
        "ok": result.ok,
        "gamma": _finite_or_none(result.gamma),
        "gamma_history": [float(g) for g in result.gamma_history],
        "iterations": result.iterations,
        "iterations_requested": spec.design.iterations,
        "initial_gains": {"observer_gamma": result.gamma_observer0,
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
                   "retries": result.retries},
        "timings": {k: round(v, 6) for k, v in result.timings.items()},
        "files": files or {},
    }


def _tmp_in(directory: Path, name: str) -> str:
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    return tmp


def write_atomic(payloads: dict[Path, bytes]) -> None:
    """Write several files so that each is either the old one or the complete new one."""
    tmps: dict[Path, str] = {}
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
    finally:
        for tmp in tmps.values():
            if os.path.exists(tmp):
                os.unlink(tmp)


def output_paths(prefix: str | Path) -> tuple[Path, Path]:
    p = Path(prefix)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


def write_design(result: DesignResult, prefix: str | Path) -> tuple[Path, Path, dict]:
    """Write PREFIX.npz and PREFIX.json atomically; returns their paths and the JSON document."""
    npz_path, json_path = output_paths(prefix)
    buf = io.BytesIO()
    np.savez(buf, **npz_arrays(result))
    doc = result_dict(result, files={"npz": str(npz_path), "json": str(json_path)})
    text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
    write_atomic({npz_path: buf.getvalue(), json_path: text.encode("utf-8")})
    return npz_path, json_path, doc
