/* The interface between the compiled kernels and mrdesign/solvers/ckernel.py, which reads this
 * file (it ships with the package): the interface version, the largest block the kernels
 * take, and the order of mrd_analysis_hsd's options array. Each option is a field of
 * mrdesign.settings.Settings or an argument of the call; none has a value here. */

#ifndef MRDESIGN_ABI_H
#define MRDESIGN_ABI_H

#define MRD_ABI 7
#define MRD_MAX_BLOCK 64

#define MRD_HSD_OPTIONS(X) \
    X(reltol) X(reltol_ok) X(ptol) X(dtol) X(refine) X(ridge) X(centre) X(inftol) \
    X(max_iter) X(stall) X(stall_from) X(step) X(expon) X(blas_from) X(ridge_1) X(ridge_2) \
    X(ridge_3) X(dtol_ok) X(threads) X(stall_ok) X(single_from) X(single_steps) \
    X(single_rtol)

#define MRD_OPTION_INDEX(name) MRD_O_##name,
enum { MRD_HSD_OPTIONS(MRD_OPTION_INDEX) MRD_O_COUNT };
#undef MRD_OPTION_INDEX

#endif
