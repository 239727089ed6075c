"""The rate study's files (``mrdesign rates --out PREFIX``): PREFIX.json (every row), PREFIX.csv
and PREFIX.png (γ* against cost, the front highlighted), written atomically."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from mrdesign.io.results import json_safe, write_atomic


def study_files(study, prefix: str | Path, figure: bool = True) -> dict[Path, bytes]:
    """{path: bytes} of the study; the figure only when ``figure`` (matplotlib installed)."""
    p = Path(prefix)
    doc = json_safe(study.to_dict())
    files = {p.with_name(p.name + ".json"):
             (json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()}
    buf = io.StringIO()
    channels = sorted({c for r in study.rows for c in r["periods"]})
    w = csv.writer(buf)
    w.writerow(["index"] + [f"period_{c}" for c in channels] + [f"offset_{c}" for c in channels]
               + ["M", "cost", "gamma_star", "on_front", "status"])
    for r in study.rows:
        w.writerow([r["index"]] + [r["periods"].get(c, "") for c in channels]
                   + [r["offsets"].get(c, "") for c in channels]
                   + [r["M"] if r["M"] is not None else "", f"{r['cost']:.12g}",
                      "" if r["gamma_star"] is None else f"{r['gamma_star']:.12g}",
                      int(r["on_front"]), r["status"]])
    files[p.with_name(p.name + ".csv")] = buf.getvalue().encode()
    if figure:
        files[p.with_name(p.name + ".png")] = _figure(study)
    return files


def _figure(study) -> bytes:
    from mrdesign.io.plots import require_matplotlib

    plt = require_matplotlib()
    ok = [r for r in study.rows if r["gamma_star"] is not None]
    front = study.front
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.scatter([r["cost"] for r in ok], [r["gamma_star"] for r in ok], s=14, color="0.6",
               label="schedule")
    ax.plot([r["cost"] for r in front], [r["gamma_star"] for r in front], "o-", color="C3",
            ms=5, label="Pareto front")
    for r in front:
        ax.annotate(", ".join(f"{c} {v:g}" for c, v in r["rates"].items()),
                    (r["cost"], r["gamma_star"]), textcoords="offset points", xytext=(4, 4),
                    fontsize=7)
    ax.set_xlabel("cost (per sample, summed per second)" if study.base_period != "1 step"
                  else "cost (per sample, summed per step)")
    ax.set_ylabel("γ* (the best γ of the schedule)")
    ax.set_title(f"{study.spec}: sampling rates against γ*")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def write_study(study, prefix: str | Path, figure: bool = True) -> list[Path]:
    files = study_files(study, prefix, figure)
    write_atomic(files)
    return list(files)
