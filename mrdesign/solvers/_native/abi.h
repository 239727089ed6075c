/* The interface between the compiled kernels and mrdesign/solvers/ckernel.py, which reads this
 * file (it ships with the package): the interface version, the largest block the kernels
 * take, the order of mrd_analysis_hsd's and mrd_newton_blocks' options arrays and the former's
 * status codes. Each option is a
 * field of mrdesign.settings.Settings or an argument of the call; none has a value here. */

#ifndef MRDESIGN_ABI_H
#define MRDESIGN_ABI_H

#define MRD_ABI 8
#define MRD_MAX_BLOCK 64

#define MRD_HSD_OPTIONS(X) \
    X(reltol) X(reltol_ok) X(ptol) X(dtol) X(refine) X(ridge) X(centre) X(inftol) \
    X(max_iter) X(stall) X(stall_from) X(step) X(expon) X(blas_from) X(ridge_1) X(ridge_2) \
    X(ridge_3) X(dtol_ok) X(threads) X(stall_ok) X(single_from) X(single_steps) \
    X(single_rtol) X(start_shift)

#define MRD_OPTION_INDEX(name) MRD_O_##name,
enum { MRD_HSD_OPTIONS(MRD_OPTION_INDEX) MRD_O_COUNT };
#undef MRD_OPTION_INDEX

/* the order of mrd_newton_blocks' options array (Problem 1's barrier method) */
#define MRD_BARRIER_OPTIONS(X) \
    X(tol) X(centred) X(growth) X(max_steps) X(line_steps) X(step_cap) X(t_floor) X(halvings)

#define MRD_BARRIER_INDEX(name) MRD_B_##name,
enum { MRD_BARRIER_OPTIONS(MRD_BARRIER_INDEX) MRD_B_COUNT };
#undef MRD_BARRIER_INDEX

/* mrd_analysis_hsd's status codes, 0 first: X(name) is code n for the n-th name */
#define MRD_HSD_STATUS(X) \
    X(ok) X(size) X(memory) X(singular) X(cone) X(eig) X(stalled) X(infeasible) \
    X(max_iterations) X(numerical_error) X(scaling) X(svd)

#endif
