"""``mrdesign simulate``: the multi-rate loop step by step, Gsim = ‖z‖₂/‖d‖₂."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import Design, Gains, Json, Quiet, design_path, escape, guard, out, seconds


def simulate(
    design: Design = None,
    gains: Gains = None,
    steps: Annotated[Optional[int], typer.Option(min=1, max=10_000_000,
                                                 help="Horizon [default: the spec's "
                                                 "simulation.steps, 600]")] = None,
    seed: Annotated[Optional[int], typer.Option(min=0, help="Noise seed [default: the "
                                                "spec's simulation.seed]")] = None,
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PREFIX",
        help="Prefix of the trace files PREFIX.npz (or .csv) and PREFIX.json; a folder "
             "(existing, or ending in /) takes the default name [default: the NPZ's stem + "
             "'-trace']")] = None,
    csv: Annotated[bool, typer.Option("--csv", help="Write the trace as CSV instead of NPZ.")
                   ] = False,
    plot: Annotated[Optional[Path], typer.Option("--plot", metavar="DIR", help="Write PNG figures into this "
                                                 "folder (needs matplotlib).")] = None,
    zero_initial: Annotated[bool, typer.Option("--zero-initial", help="Start from x(0) = "
                                               "x̂(0) = 0 (then Gsim < γ must hold).")] = False,
    model: Annotated[Optional[str], typer.Option(
        "--model", metavar="NAME", help="For a design of a family (models:), the model "
                                        "that is the physical plant [default: nominal].")
    ] = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Simulate the multi-rate loop step by step and report Gsim = ‖z‖₂ / ‖d‖₂.

    Uses the spec stored in the NPZ: its simulation block, whose defaults are x(0) = 0,
    x̂(0) = 0, dv ~ N(0, 0.1²), dw ~ N(0, 0.05²), noise off after k = 500, 600 steps
    (specs/paper.yaml sets the paper's x(0) = [3, 3, 3]). A sensor's sample exists only when it is read (NaN in the trace otherwise), an
    actuator changes only when it is updated. A controller file from `mrdesign bound` runs
    its own law from x_c = 0. --plot DIR writes gamma_history.png and errors.png (observer
    designs), states.png (estimates dashed), signals.png (inputs and readings) and
    schedule.png. A design for a family (models:) runs on the nominal model unless --model
    NAME says which; the Gsim of every model is reported too, and --plot adds models.png
    (every model's states overlaid). For a continuous plant the plant is also evaluated
    between the samples (simulation.substeps points per step, exactly: the input and the
    noise are held over a step): the peak of z between the samples is reported, and the
    figures draw the state between them.
    """
    gains = design_path(design, gains)

    def run():
        from mrdesign.api import simulate_files
        from mrdesign.io.results import json_safe

        d, spec, doc, figures = simulate_files(gains, out_prefix, steps=steps, seed=seed,
                                               zero_initial=zero_initial, model=model, csv=csv,
                                               plot=plot)
        family = "models" in doc
        if as_json:
            sys.stdout.write(json.dumps(json_safe({**doc, "figures": figures}), indent=2,
                                        sort_keys=True) + "\n")
            return
        if quiet:
            return
        out.print(f"Gsim = ‖z‖₂/‖d‖₂ = [bold]{doc['gsim']:.4f}[/] over {doc['steps']} steps"
                  f"{seconds(doc['steps'], spec.sample_time)} (seed {doc['seed']}); γ = {d.gamma:.4f}"
                  + (f" (model {escape(doc['model'])})" if family else ""))
        if doc.get("intersample"):
            its = doc["intersample"]
            out.print(f"peak ‖z‖ between the samples {its['z_peak']:.4g} at t = "
                      f"{its['t_peak']:.4g} s (at the samples {its['z_peak_at_samples']:.4g}; "
                      f"{its['substeps']} points per step)")
        if family:
            out.print("every model, the same noise: " + ", ".join(
                f"{escape(name)} Gsim {g:.4f}" for name, g in doc["models"].items()))
        for f in doc["files"].values():
            out.print(f"wrote {escape(str(f))}")
        for f in figures:
            out.print(f"wrote {escape(str(f))}")

    guard(run, as_json)
