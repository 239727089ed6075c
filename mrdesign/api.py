"""Whole operations on files, one function per CLI command (the CLI only renders)."""

from __future__ import annotations

from pathlib import Path

from .analysis import AnalysisReport, analyze_design
from .errors import SpecError
from .results import LoadedDesign, load_design


def _names(spec_yaml: str):
    """Channel names from a stored spec, or None when it does not validate."""
    from .spec import spec_from_text

    try:
        s = spec_from_text(spec_yaml)
    except Exception:  # noqa: BLE001 - names are cosmetic; a bad stored spec must not stop us
        return None, None
    return [c.name for c in s.sensors], [c.name for c in s.actuators]


def analyze_file(gains: str | Path, spec: str | Path | None = None,
                 rtol: float = 1e-4) -> tuple[LoadedDesign, AnalysisReport, str]:
    """Read a design NPZ and check it, on its own plant or on the plant and schedule of
    another spec (same M and dimensions). Returns the design, the report and what was used."""
    d = load_design(gains)
    sensors, actuators = _names(d.spec_yaml)
    plant, E1k, E2k, used = d.plant, d.E1k, d.E2k, "the plant stored in the NPZ"
    if spec is not None:
        from .periodic import plant_from_spec
        from .spec import load_spec

        s = load_spec(spec)
        plant, sched, E1k, E2k = plant_from_spec(s)
        mine = {"M": d.plant.M, "N_d": d.plant.N_d, "m": d.plant.m, "q": d.plant.q,
                "disturbances m2+q2": d.plant.n_d, "evaluated outputs p": d.E1k.shape[1]}
        theirs = {"M": plant.M, "N_d": plant.N_d, "m": plant.m, "q": plant.q,
                  "disturbances m2+q2": plant.n_d, "evaluated outputs p": E1k.shape[1]}
        diff = [f"{k} = {theirs[k]} (the gains have {mine[k]})" for k in mine
                if mine[k] != theirs[k]]
        if diff:
            raise SpecError([f"does not match the gains in {gains}: " + "; ".join(diff)],
                            str(spec))
        sensors, actuators = list(sched.sensor_names), list(sched.actuator_names)
        used = f"the plant and schedule of {spec}"
    report = analyze_design(plant, d.F, d.L, E1k, E2k, sensors, actuators, rtol=rtol)
    return d, report, used
