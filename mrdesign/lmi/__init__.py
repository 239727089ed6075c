"""The LMIs of the method as problem data: Theorem 5.1 (the analysis LMI (A) and its
certificate, :mod:`.analysis`), Theorems 5.2 and 5.3 (initial gains, :mod:`.initial`),
Problem 1 (:mod:`.problem1`), the paper's dense cyclic forms (:mod:`.cyclic`) and the
optimality bound's SDP (:mod:`.bound`). Each is written once, against a backend of
:mod:`mrdesign.solvers.conic` (Clarabel's own form assembled in numpy, or an expression
layer that cvxpy also provides); no solver is chosen here, that is :mod:`mrdesign.solvers`.

Strict LMIs do not exist in floating point: every ``≺ 0`` is imposed as ``≼ -μ·I`` and every
``P ≻ 0`` as ``P ≽ μ·I``. The analysis and Problem 1 take μ = ``Settings.lmi.margin_rel`` ·
max(1, γ_ref) with γ_ref the current estimate of γ (:func:`.blocks.margin_for`). The margin
only keeps the problems strictly posed (the reported γ is certified separately); it moves the
LMI optimum by roughly μ times the loop's state amplification, so it stays small and grows
with γ, not γ²: with μ ∝ γ², random problems with γ in the hundreds have their LMI optimum
off by 1e-4 to 2e-3, with μ ∝ γ by about 1e-6.

Structural zeros: F_k is built as T̂_k' F̂_k, where the rows of T̂_k select the actuators
updated at k and F̂_k is the variable, and L_k as L̂_k Ŝ_k likewise; a row (column) of a
channel that is not active at k is therefore a constant 0 in the problem, and exactly 0.0 in
the result.
"""
