"""A design checked on every model of a family of plants (``models:``): one
:class:`mrdesign.checks.verify.AnalysisReport` per model, the family's verdict and its worst
model."""

from __future__ import annotations

from dataclasses import dataclass

from mrdesign.checks.verify import AnalysisReport


def report_gamma(report: AnalysisReport) -> float:
    """A report's γ: the certified one, else the exact norm."""
    return report.certificate.gamma if report.certificate.valid else report.lifted_hinf_norm


@dataclass
class FamilyReport:
    """Every model's report; the family verifies when each model does, and its γ is the
    worst model's."""

    models: list[tuple[str, AnalysisReport]]

    @property
    def worst(self) -> tuple[str, AnalysisReport]:
        """The model that fails, or else the one of the largest γ."""
        return max(self.models, key=lambda nr: (not nr[1].ok, report_gamma(nr[1])))

    @property
    def problems(self) -> list[str]:
        return [f"model {name}: {p}" for name, r in self.models for p in r.problems]

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict:
        """The worst model's report, with every model's (``models``) and ``worst_model``."""
        name, worst = self.worst
        return {**worst.to_dict(), "ok": self.ok, "problems": self.problems,
                "worst_model": name,
                "models": [{"name": n, **r.to_dict()} for n, r in self.models]}
