"""Figures (matplotlib, the ``plot`` extra): the paper's Figs. 3-5, the inputs and readings, and
the sampling schedule.

Every function writes one PNG and returns its path; :func:`require_matplotlib` raises a
PlotError with the install hint when matplotlib is missing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrdesign.errors import MrDesignError


class PlotError(MrDesignError):
    exit_code = 2


def require_matplotlib():
    try:
        import matplotlib
    except ImportError:
        raise PlotError("plots need matplotlib: pip install 'mrdesign[plot]' "
                        "(or pip install matplotlib)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_folder(directory: str | Path) -> Path:
    """Check, before anything is written, that figures can go into ``directory``: matplotlib
    is installed and the path is a folder or can become one. Returns the path."""
    import os

    require_matplotlib()
    p = Path(directory)
    if p.exists() and not p.is_dir():
        raise PlotError(f"--plot {p}: exists and is not a folder (figures go into a folder)")
    ancestor = p
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise PlotError(f"--plot {p}: {ancestor} is a file, so the folder cannot be created")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PlotError(f"--plot {p}: {ancestor} is not writable")
    return p


def _save(fig, path: Path) -> Path:
    """Lay out, write the PNG atomically, close the figure."""
    import io

    import matplotlib.pyplot as plt

    from mrdesign.io.results import write_atomic

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    write_atomic({path: buf.getvalue()})
    return path


def gamma_limits(history, span: float = 1e-3) -> tuple[float, float] | None:
    """The γ axis' limits when the history varies by less than ``span`` of γ: that range
    around it, so that changes at rounding level show as the flat line they are, not as a fall
    across the whole axis. None: matplotlib's own limits."""
    h = np.asarray(history, dtype=float)
    h = h[np.isfinite(h)]
    if not len(h):
        return None
    lo, hi = float(h.min()), float(h.max())
    pad = (span * abs(hi) - (hi - lo)) / 2
    return (lo - pad, hi + pad) if pad > 0 else None


def plot_gamma_history(history, path: Path, title: str = "") -> Path:
    """γ by iteration of Algorithm 1 (the paper's Fig. 3)."""
    plt = require_matplotlib()
    h = np.asarray(history, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(np.arange(len(h)), h, marker="o", ms=3, lw=1.5, color="C0")
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")   # γ itself, not γ - c
    ax.xaxis.get_major_locator().set_params(integer=True)
    limits = gamma_limits(h)
    if limits is not None:
        ax.set_ylim(*limits)
    ax.set_xlabel("iteration i of Algorithm 1")
    ax.set_ylabel("γ (l2-induced norm)")
    ax.set_title(title or "Transition of γ by iteration")
    ax.grid(True, alpha=0.3)
    ax.annotate(f"γ = {h[-1]:.6g}", xy=(len(h) - 1, h[-1]), xytext=(-90, 25),
                textcoords="offset points", arrowprops={"arrowstyle": "->"})
    return _save(fig, path)


def _time_axis(trace, sample_time: float | None):
    """(the time axis, its label): seconds when the sample time is known, else steps k."""
    if sample_time is None:
        return trace.k, "k"
    return trace.k * sample_time, "t [s]"


def _state_labels(labels, n: int) -> list[str]:
    return list(labels) if labels is not None else [f"x{i + 1}" for i in range(n)]


def plot_states(trace, n: int, path: Path, sample_time: float | None = None,
                labels=None, fine=None) -> Path:
    """Plant states (solid) with their estimates (dashed) (the paper's Fig. 4); ``labels``
    names the n states (``angle [rad]``; default x1 .. xn). With ``fine`` (the plant between
    the samples) the state is drawn on its fine grid, its sample values as dots."""
    plt = require_matplotlib()
    t, xlabel = _time_axis(trace, sample_time)
    names = _state_labels(labels, n)
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        if fine is not None:
            ax.plot(fine.t, fine.x[:, i], color=f"C{i}", lw=1.0, label="state")
            ax.plot(t, trace.x[:, i], ".", color=f"C{i}", ms=2.5, label="at the samples")
        else:
            ax.plot(t, trace.x[:, i], color=f"C{i}", lw=1.3, label="state")
        if trace.xhat.shape[1]:
            ax.plot(t, trace.xhat[:, i], color=f"C{i}", lw=1.3, ls="--", label="estimate")
        ax.set_ylabel(names[i])
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title("Plant states and their estimates" if trace.xhat.shape[1]
                         else "Plant states")
    return _save(fig, path)


def plot_errors(trace, n: int, path: Path, sample_time: float | None = None,
                labels=None) -> Path:
    """Estimation errors e = x - x̂ (the paper's Fig. 5), one line per named state."""
    plt = require_matplotlib()
    t, xlabel = _time_axis(trace, sample_time)
    names = _state_labels(labels, n)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for i in range(n):
        ax.plot(t, trace.e[:, i], lw=1.2, label=f"error of {names[i]}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("estimation error x - x̂")
    ax.set_title("Estimation error")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_models(traces: dict, n: int, path: Path, sample_time: float | None = None,
                labels=None) -> Path:
    """The plant states of every model of a family under the one controller (the same
    noise), overlaid: one panel per state, one line per model."""
    plt = require_matplotlib()
    names = _state_labels(labels, n)
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for j, (model, trace) in enumerate(traces.items()):
        t, xlabel = _time_axis(trace, sample_time)
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(t, trace.x[:, i], color=f"C{j}", lw=1.1, label=model)
    for i, ax in enumerate(axes[:, 0]):
        ax.set_ylabel(names[i])
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title("Plant states of every model under the one controller")
    return _save(fig, path)


def plot_signals(trace, sensor_names, actuator_names, path: Path,
                 sample_time: float | None = None, T=None) -> Path:
    """The actuator inputs u (as the plant receives them; with the schedule ``T`` (M, m),
    ticks at the instants each is updated) and the sensor readings y (dots at the instants
    a sensor is read; gaps where it is not)."""
    plt = require_matplotlib()
    t, xlabel = _time_axis(trace, sample_time)
    rows = [("u", j, name) for j, name in enumerate(actuator_names)] + [
        ("y", i, name) for i, name in enumerate(sensor_names)]
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 1.6 * len(rows) + 0.8), sharex=True,
                             squeeze=False)
    for ax, (kind, i, name) in zip(axes[:, 0], rows):
        if kind == "u":
            ax.step(t, trace.u[:, i], where="post", color="C3", lw=1.2)
            if T is not None:
                upd = np.asarray(T)[trace.k % len(T), i] > 0
                ax.plot(t[upd], trace.u[upd, i], "|", color="C3", ms=6)
            ax.set_ylabel(f"{name}\n(actuator)")
        else:
            ax.plot(t, trace.y[:, i], ".", ms=3, color="C0")
            ax.set_ylabel(f"{name}\n(sensor)")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title("Actuator inputs and sensor readings")
    return _save(fig, path)


def plot_schedule(S: np.ndarray, T: np.ndarray, sensor_names, actuator_names,
                  path: Path, sample_time: float | None = None) -> Path:
    """Which channel is active at which k over one period (with its time in seconds when
    the sample time is known)."""
    plt = require_matplotlib()
    M = S.shape[0]
    names = [f"{n} (sensor)" for n in sensor_names] + [f"{n} (actuator)" for n in actuator_names]
    act = np.hstack([S, T]).T
    fig, ax = plt.subplots(figsize=(max(4.5, 0.45 * M + 2.5), 0.5 * len(names) + 1.2))
    for r in range(len(names)):
        color = "C0" if r < S.shape[1] else "C3"
        for k in range(M):
            if act[r, k]:
                ax.add_patch(plt.Rectangle((k - 0.4, r - 0.35), 0.8, 0.7, color=color))
    ax.set_xlim(-0.6, M - 0.4)
    ax.set_ylim(len(names) - 0.5, -0.5)
    ax.set_xticks(range(M))
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(names)
    ax.set_xlabel(f"k (one period, M = {M})" if sample_time is None else
                  f"k, at t = k · {sample_time:g} s (one period, M = {M}: {M * sample_time:g} s)")
    ax.set_title("Sampling schedule:\nsensor read / actuator updated", fontsize=10)
    ax.grid(True, axis="x", alpha=0.3)
    return _save(fig, path)
