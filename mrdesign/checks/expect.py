"""The ``expect`` block of a spec checked against a result document (``synth --check``)."""

from __future__ import annotations


def check_expectations(expect: dict, doc: dict) -> tuple[list[str], list[str]]:
    """(failures, notes): one line per expectation not met, and per one that cannot be checked.
    For a family of plants γ is the worst model's and ``stable`` holds for every model."""
    failures: list[str] = []
    notes: list[str] = []
    gamma = doc.get("gamma")
    if "gamma_max" in expect and not (gamma is not None and gamma <= expect["gamma_max"]):
        failures.append(f"expect.gamma_max: γ = {gamma:.6g} exceeds {expect['gamma_max']:g}")
    if "stable" in expect:
        # a family (models): every model's loop; γ above is already the worst model's
        loops = [(m["name"], m["stability"]) for m in doc.get("models") or []] or [
            (None, doc["stability"])]
        for name, st in loops:
            stable = bool(st["stable"])
            if stable != expect["stable"]:
                failures.append(f"expect.stable: closed loop{'' if name is None else ' of model ' + name}"
                                f" is {'stable' if stable else 'unstable'}"
                                f" (ρ = {st['rho_closed_loop']:.4g}), expected "
                                f"{'stable' if expect['stable'] else 'unstable'}")
    if "lifted_rtol" in expect:
        rel = doc["verification"].get("relative_difference")
        if rel is None or rel > expect["lifted_rtol"]:
            failures.append(f"expect.lifted_rtol: |γ - lifted norm| / γ = {rel} exceeds "
                            f"{expect['lifted_rtol']:g}")
    if "iterations_max" in expect and doc["iterations"] > expect["iterations_max"]:
        failures.append(f"expect.iterations_max: ran {doc['iterations']} iterations, more than "
                        f"{expect['iterations_max']}")
    if "gap_max" in expect:
        if doc.get("gap") is None:
            notes.append("expect.gap_max: not checked (no reliable optimality bound for "
                         "this spec)")
        elif doc["gap"] > expect["gap_max"]:
            failures.append(f"expect.gap_max: gap = {doc['gap']:.6g} exceeds "
                            f"{expect['gap_max']:g}")
    return failures, notes
