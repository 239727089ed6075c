"""Algorithm 1 (:mod:`.algorithm`), the steps of one run (:mod:`.run`), its result
(:mod:`.result`) and the optimality bound γ* (:mod:`.bound`)."""

from mrdesign.design.algorithm import synthesize
from mrdesign.design.result import DesignResult

__all__ = ["DesignResult", "synthesize"]
