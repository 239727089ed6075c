"""``mrdesign new``: the template spec (:mod:`mrdesign.spec.template`) written to a file."""

from __future__ import annotations

from pathlib import Path

from mrdesign.errors import SpecError
from mrdesign.io.results import write_atomic
from mrdesign.spec.template import template_text


def write_template(path: str | Path, n: int = 3, m: int = 2, q: int = 2,
                   force: bool = False, from_mat: str | Path | None = None,
                   sample_time: float | None = None) -> Path:
    """Write the template to ``path`` (atomically); refuse to overwrite unless ``force``.
    With ``sample_time``, the continuous-time template (channels in Hz and seconds, inputs
    held). With ``from_mat``, the spec of a MATLAB file's A, B, C, D, Ts instead
    (:func:`mrdesign.spec.frommodel.spec_text_from_mat`)."""
    p = Path(path)
    if p.exists() and not force:
        raise SpecError(["already exists (use --force to overwrite)"], str(p))
    if p.suffix not in (".yaml", ".yml"):
        raise SpecError(["expected a file name ending in .yaml or .yml"], str(p))
    if from_mat is not None:
        from mrdesign.spec.frommodel import spec_text_from_mat

        text = spec_text_from_mat(from_mat, sample_time)
    else:
        text = template_text(n, m, q, name=p.stem, sample_time=sample_time)
    write_atomic({p: text.encode("utf-8")})
    return p
