/* The Schur complement's block Cholesky and its block solves on the BLAS and LAPACK the
 * caller registers (mrd_set_blas: scipy's, from its Cython capsules; Fortran interface,
 * 32-bit integers), the cycle cut into two chains: in double precision, and in single
 * precision for _schur.c's refined solves of large blocks (the same code, _chains.inc,
 * included once per precision). */

#include <stdlib.h>
#include <string.h>

#include "_schur.h"

#ifndef _WIN32
#include <pthread.h>
#define MRD_PTHREADS 1
#endif

#define REAL double
#define SFX(name) name##_d
#include "_chains.inc"
#undef REAL
#undef SFX

#define REAL float
#define SFX(name) name##_f
#include "_chains.inc"
#undef REAL
#undef SFX

/* register or clear the external routines: fn[0..5] double precision (dgemm, dsyrk, dtrsm,
 * dpotrf, dgemv, dtrsv), fn[6..11] single (sgemm, ...); a precision with any NULL is not
 * used, and single precision only with double */
void mrd_set_blas(void *const *fn)
{
    if (!set_routines_d(fn))
        set_routines_f(NULL);
    else
        set_routines_f(fn + 6);
}

/* 1: double precision registered, 2: single too, 0: none */
int mrd_blas_set(void)
{
    return bl_d.gemm == NULL ? 0 : bl_f.gemm == NULL ? 1 : 2;
}

MRD_INTERNAL int chains_ready(int single)
{
    return single ? bl_f.gemm != NULL : bl_d.gemm != NULL;
}
