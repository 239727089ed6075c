/* The structured analysis LMI solver (mrdesign/solvers/ipm.py's analysis() with
 * mrdesign/solvers/hsd.py's solve()) in C, for blocks Z_k of up to MAXS rows.
 *
 *   minimise γ²  s.t.  Z_k(y) = C_k - W_k'P_{k+1}W_k + [P_k 0; 0 0] + γ²Jγ ≽ 0
 *
 * by the homogeneous self-dual method of hsd.py (CVXOPT's conelp: Nesterov-Todd scaling,
 * Mehrotra's correction, the default start), its KKT systems solved by the Schur complement
 * in P-space, block-cyclic, factored by block Cholesky, each solve refined once against H
 * applied exactly (the settings' ipm_refine); large blocks are factored in single precision
 * first, each solve refined until its residual is that of a double one (_schur.c). The same
 * algorithm line by line as the numpy code,
 * which stays the reference (tests compare the two) and the fallback: any failure here
 * returns a non-zero status and the caller uses another solver. Eigen- and singular value
 * decompositions of the s×s blocks by the QL method and one-sided Jacobi; the Schur
 * complement (its assembly, factorisation and solves) is _schur.c.
 *
 * Row-major arrays: W (M, N, s) = [Acl_k Bcl_k], C (M, s, s); y (M·N(N+1)/2 + 1), out. */


#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_schur.h"

/* the status codes, in abi.h's order (ckernel.py reads their names from there) */
#define MRD_STATUS_CODE(name) H_##name,
enum { MRD_HSD_STATUS(MRD_STATUS_CODE) H_COUNT };
#undef MRD_STATUS_CODE
enum { H_OK = H_ok, H_SIZE = H_size, H_MEMORY = H_memory, H_SINGULAR = H_singular,
       H_CONE = H_cone, H_EIG = H_eig, H_STALL = H_stalled, H_INFEASIBLE = H_infeasible,
       H_MAXITER = H_max_iterations, H_NUMERIC = H_numerical_error, H_SCALING = H_scaling,
       H_SVD = H_svd };

/* ---------------------------------------------------------------------------------------- */
/* the s×s blocks' decompositions */

/* A = U diag(S) V' by one-sided Jacobi on A's columns (held as the rows of Bt, so that
 * every rotation runs along contiguous memory; A n×n nonsingular); 0 on failure */
static int jacobi_svd(int n, const double *A, double *U, double *S, double *V)
{
    double Bt[MAXS * MAXS], Vt[MAXS * MAXS];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            Bt[i * n + j] = A[j * n + i];
            Vt[i * n + j] = i == j ? 1.0 : 0.0;
        }
    int converged = 0;
    for (int sweep = 0; sweep < 60 && !converged; sweep++) {
        int rotated = 0;
        for (int i = 0; i < n - 1; i++)
            for (int j = i + 1; j < n; j++) {
                double *bi = Bt + i * n, *bj = Bt + j * n;
                double al = 0.0, be = 0.0, ga = 0.0;
                for (int k = 0; k < n; k++) {
                    al += bi[k] * bi[k];
                    be += bj[k] * bj[k];
                    ga += bi[k] * bj[k];
                }
                if (ga == 0.0 || fabs(ga) <= n * DBL_EPSILON * sqrt(al * be))
                    continue;
                rotated = 1;
                double zeta = (be - al) / (2.0 * ga);
                double t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                double *vi = Vt + i * n, *vj = Vt + j * n;
                for (int k = 0; k < n; k++) {
                    double x = bi[k], y = bj[k];
                    bi[k] = c * x - s * y;
                    bj[k] = s * x + c * y;
                    double v = vi[k], w = vj[k];
                    vi[k] = c * v - s * w;
                    vj[k] = s * v + c * w;
                }
            }
        converged = !rotated;
    }
    if (!converged)
        return 0;
    for (int j = 0; j < n; j++) {
        double nr = 0.0;
        for (int k = 0; k < n; k++)
            nr += Bt[j * n + k] * Bt[j * n + k];
        nr = sqrt(nr);
        if (!(nr > 0.0) || !isfinite(nr))
            return 0;
        S[j] = nr;
        for (int k = 0; k < n; k++) {
            U[k * n + j] = Bt[j * n + k] / nr;
            V[k * n + j] = Vt[j * n + k];
        }
    }
    return 1;
}

/* min eigenvalue of each symmetric block, negated, max over blocks: min {t | X + tI ≽ 0} */
static int max_step(int M, int s, const double *X, double *out)
{
    double A[MAXS * MAXS], w[MAXS];
    double best = -INFINITY;
    for (int k = 0; k < M; k++) {
        const double *Xk = X + (size_t)k * s * s;
        for (int i = 0; i < s; i++)          /* lower triangle of (X + X')/2 */
            for (int j = 0; j <= i; j++)
                A[i * s + j] = 0.5 * (Xk[i * s + j] + Xk[j * s + i]);
        if (!eigvalsh(s, A, w))
            return 0;
        for (int i = 0; i < s; i++)
            if (-w[i] > best)
                best = -w[i];
    }
    *out = best;
    return 1;
}

/* ---------------------------------------------------------------------------------------- */
/* the homogeneous self-dual method (hsd.solve) */

static void set_U(Ctx *c, const double *rti)
{
    int s = c->s;
    for (int k = 0; k < c->M; k++)
        mmt(s, s, s, BLK(rti, k, s), BLK(rti, k, s), BLK(c->U, k, s));
}

typedef struct {
    Ctx *c;
    const double *r, *rti;
    double *lsum, *x1, *z1, *th;
    double dgi, lt, z1z1;
} F6;

/* hsd.solve's f6_no_ir; bs is overwritten; outputs ux, uz, *ut, us, *uk */
static void f6(F6 *f, const double *bx, const double *bz_in, double btau, double *bs,
               double bkappa, double *ux, double *uz, double *ut, double *us, double *uk)
{
    Ctx *c = f->c;
    int M = c->M, s = c->s, nv = c->nv;
    size_t nz = (size_t)M * s * s;
    double *bz = c->wk3;
    double T[MAXS * MAXS];
    for (size_t i = 0; i < nz; i++)
        bs[i] = -2.0 * bs[i] / f->lsum[i];
    for (int k = 0; k < M; k++) {
        mm(s, s, s, BLK(f->r, k, s), BLK(bs, k, s), T);
        mmt(s, s, s, T, BLK(f->r, k, s), BLK(bz, k, s));     /* r bs r' */
    }
    for (size_t i = 0; i < nz; i++)
        bz[i] = -(bz_in[i] + bz[i]);
    schur_kkt_solve(c, f->rti, bx, bz, ux, uz);
    double k = -bkappa / f->lt;
    double t = btau + k / f->dgi;
    t = f->dgi * (t + ux[nv - 1] + dotv(nz, f->th, uz)) / f->z1z1;
    for (int i = 0; i < nv; i++)
        ux[i] += t * f->x1[i];
    for (size_t i = 0; i < nz; i++) {
        uz[i] += t * f->z1[i];
        us[i] = bs[i] - uz[i];
    }
    *ut = t;
    *uk = k - t;
}

/* the NT scaling of (s, z): r, rti, λ (hsd._scaling) */
static int scaling(int M, int s, const double *sv, const double *z, double *r, double *rti,
                   double *lam)
{
    double Ls[MAXS * MAXS], Lz[MAXS * MAXS], A[MAXS * MAXS], U[MAXS * MAXS], V[MAXS * MAXS];
    for (int k = 0; k < M; k++) {
        if (!chol(s, BLK(sv, k, s), Ls) || !chol(s, BLK(z, k, s), Lz))
            return 0;
        mtm(s, s, s, Lz, Ls, A);                  /* Lz' Ls */
        if (!jacobi_svd(s, A, U, lam + (size_t)k * s, V))
            return 0;
        double *rk = BLK(r, k, s), *tk = BLK(rti, k, s);
        /* r = solve(Lz', U) * sqrt(λ); Lz' upper triangular */
        for (int j = 0; j < s; j++) {
            double sq = sqrt(lam[(size_t)k * s + j]);
            for (int i = s - 1; i >= 0; i--) {
                double sum = U[i * s + j];
                for (int m = i + 1; m < s; m++)
                    sum -= Lz[m * s + i] * rk[m * s + j];
                rk[i * s + j] = sum / Lz[i * s + i];
            }
            for (int i = 0; i < s; i++)
                rk[i * s + j] *= sq;
        }
        mm(s, s, s, Lz, U, tk);
        for (int i = 0; i < s; i++)
            for (int j = 0; j < s; j++)
                tk[i * s + j] /= sqrt(lam[(size_t)k * s + j]);
    }
    return 1;
}

static int all_finite(size_t n, const double *v)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* The interface's version (abi.h): mrdesign/solvers/ckernel.py refuses a build with another
 * (a stale extension from an older checkout would be called with the wrong arguments). */
int mrd_abi(void) { return MRD_ABI; }

/* The analysis LMI's primal point (y, its iterations), or a non-zero status.
 *
 * centre_steps: pure centring steps (σ = 1, no second-order term, the residuals kept) taken
 * after the stopping rule is first met, the point returned after them: the last
 * predictor-corrector steps leave the iterate near the boundary of the optimal face, and
 * Problem 1 does better from a more central P (Clarabel's more central P gives Algorithm 1
 * better paths; on the paper, γ 30.5993 with two such steps against 30.6015 without). They do
 * not make one P less sensitive to the data's rounding. */
int mrd_analysis_hsd(int M, int N, int s, const double *W, const double *C, const double *opt,
                     int nopt, double *y_out, int *iterations)
{
    if (nopt != MRD_O_COUNT)
        return H_SIZE;
    if (M < 3 || N < 1 || s <= N || s > MAXS)
        return H_SIZE;
    const double RELTOL = opt[MRD_O_reltol], RELTOL_OK = opt[MRD_O_reltol_ok];
    const double PTOL = opt[MRD_O_ptol], DTOL = opt[MRD_O_dtol], INFTOL = opt[MRD_O_inftol];
    const double DTOL_OK = opt[MRD_O_dtol_ok];
    const double STEP = opt[MRD_O_step], ridge = opt[MRD_O_ridge];
    const int refine = (int)opt[MRD_O_refine], MAX_ITER = (int)opt[MRD_O_max_iter];
    const int STALL = (int)opt[MRD_O_stall], STALL_FROM = (int)opt[MRD_O_stall_from];
    const int EXPON = (int)opt[MRD_O_expon], STALL_OK = (int)opt[MRD_O_stall_ok];
    int centre_steps = (int)opt[MRD_O_centre];
    if (MAX_ITER < 0 || STALL < 1 || EXPON < 1 || STALL_OK < 0)
        return H_SIZE;
    Ctx cx, *c = &cx;
    memset(c, 0, sizeof(Ctx));
    int np = N * (N + 1) / 2, nv = M * np + 1;
    c->M = M;
    c->N = N;
    c->s = s;
    c->np = np;
    c->nv = nv;
    c->refine = refine;
    c->ridges[0] = opt[MRD_O_ridge_1];
    c->ridges[1] = opt[MRD_O_ridge_2];
    c->ridges[2] = opt[MRD_O_ridge_3];
    c->ridge0 = ridge > 0 ? ridge : c->ridges[0];
    c->blas_from = (int)opt[MRD_O_blas_from];
    c->threads = (int)opt[MRD_O_threads];
    c->single_from = (int)opt[MRD_O_single_from];
    c->single_steps = (int)opt[MRD_O_single_steps];
    c->single_rtol = opt[MRD_O_single_rtol];
    c->W = W;
    c->C = C;
    for (int a = 0, p = 0; a < N; a++)
        for (int b = a; b < N; b++, p++) {
            c->pa[p] = a;
            c->pb[p] = b;
            c->pw[p] = a == b ? 0.5 : 1.0;
        }
    size_t nz = (size_t)M * s * s, nb = (size_t)M * np * np;
    int status = H_MEMORY, saved = 0;
    double *mem = calloc(3 * nb + 5 * (size_t)np * np + 3 * (size_t)M * np + 3 * (size_t)nv
                         + 22 * nz + 3 * (size_t)M * s + 10 * (size_t)nv
                         + 3 * ((size_t)MAX_ITER + (size_t)(centre_steps > 0 ? centre_steps : 0) + 2),
                         sizeof(double));
    if (!mem)
        return H_MEMORY;
    double *q = mem;
#define TAKE(n) (q += (n), q - (n))
    c->Ld = TAKE(nb);
    c->Ls = TAKE(nb);
    c->Ll = TAKE(nb);
    c->B = TAKE((size_t)np * np);
    c->S = TAKE(4 * (size_t)np * np);
    c->d = TAKE((size_t)M * np);
    c->h = TAKE((size_t)M * np);
    c->v = TAKE((size_t)M * np);
    c->r1 = TAKE(nv);
    c->r2 = TAKE(nv);
    c->r3 = TAKE(nv);
    c->r4 = TAKE(nv);
    c->r5 = TAKE(nv);
    c->U = TAKE(nz);
    c->wk1 = TAKE(nz);
    c->wk2 = TAKE(nz);
    c->wk3 = TAKE(nz);
    double *sv = TAKE(nz), *z = TAKE(nz), *r = TAKE(nz), *rti = TAKE(nz), *lsum = TAKE(nz);
    double *z1 = TAKE(nz), *th = TAKE(nz), *ds = TAKE(nz), *dz = TAKE(nz), *ws3 = TAKE(nz);
    double *rz = TAKE(nz), *hrz = TAKE(nz), *bs = TAKE(nz), *dss = TAKE(nz), *dzs = TAKE(nz);
    double *Qs = TAKE(nz), *Qz = TAKE(nz), *zero = TAKE(nz);
    double *lam = TAKE((size_t)M * s), *sigs = TAKE((size_t)M * s), *sigz = TAKE((size_t)M * s);
    double *x = TAKE(nv), *cvec = TAKE(nv), *rx = TAKE(nv), *hrx = TAKE(nv), *x1 = TAKE(nv);
    double *dx = TAKE(nv), *tmpv = TAKE(nv), *zv = TAKE(nv);
    size_t nhist = (size_t)MAX_ITER + (size_t)(centre_steps > 0 ? centre_steps : 0) + 2;
    double *hist = TAKE(nhist);
    /* the gap and the dual residual at the iterations whose point was within RELTOL_OK
     * (negative at the others) */
    double *ok_gap = TAKE(nhist), *ok_dres = TAKE(nhist);
#undef TAKE
    for (size_t i = 0; i < nhist; i++)
        ok_gap[i] = ok_dres[i] = -1.0;
    /* the single-precision factor's arrays, when it is to be tried (without them, or when
     * they cannot be had, every factor is in double) */
    float *fmem = NULL;
    double *cgmem = NULL;
    if (c->single_from > 0 && np >= c->single_from && np >= c->blas_from && chains_ready(1)) {
        fmem = (float *)malloc(sizeof(float) * (3 * nb + 4 * (size_t)np * np + 3 * (size_t)nv));
        cgmem = (double *)malloc(sizeof(double) * 4 * (size_t)nv);
        if (fmem && cgmem) {
            c->cg = cgmem;
            c->f32.Ld = fmem;
            c->f32.Ls = fmem + nb;
            c->f32.Ll = fmem + 2 * nb;
            c->f32.S = fmem + 3 * nb;
            c->f32.y = c->f32.S + 4 * (size_t)np * np;
            c->fr = c->f32.y + nv;
            c->fx = c->fr + nv;
        }
    }
    cvec[nv - 1] = 1.0;
    const double *h = C;
    double resz0 = fmax(1.0, sqrt(dotv(nz, h, h)));
    double resx0 = 1.0;
    /* the default start: W = I */
    for (int k = 0; k < M; k++)
        for (int i = 0; i < s; i++)
            for (int j = 0; j < s; j++) {
                double e = i == j ? 1.0 : 0.0;
                BLK(r, k, s)[i * s + j] = e;
                BLK(rti, k, s)[i * s + j] = e;
            }
    set_U(c, rti);
    if (!schur_factor(c)) {
        status = H_SINGULAR;
        goto done;
    }
    schur_kkt_solve(c, rti, zv, h, x, ds);               /* x, W uz = f(0, h) */
    for (size_t i = 0; i < nz; i++)
        sv[i] = -ds[i];
    for (int i = 0; i < nv; i++)
        tmpv[i] = -cvec[i];
    schur_kkt_solve(c, rti, tmpv, zero, dx, z);          /* _, z = f(-c, 0) */
    if (c->failed) {
        status = H_SINGULAR;
        goto done;
    }
    double ts, tz;
    if (!max_step(M, s, sv, &ts) || !max_step(M, s, z, &tz)) {
        status = H_EIG;
        goto done;
    }
    double nrms = sqrt(dotv(nz, sv, sv)), nrmz = sqrt(dotv(nz, z, z));
    if (ts >= -opt[MRD_O_start_shift] * fmax(nrms, 1.0))
        for (int k = 0; k < M; k++)
            for (int i = 0; i < s; i++)
                BLK(sv, k, s)[i * s + i] += 1.0 + ts;
    if (tz >= -opt[MRD_O_start_shift] * fmax(nrmz, 1.0))
        for (int k = 0; k < M; k++)
            for (int i = 0; i < s; i++)
                BLK(z, k, s)[i * s + i] += 1.0 + tz;
    double tau = 1.0, kappa = 1.0, gap = dotv(nz, sv, z);
    int nh = 0;
    double dg = 0, dgi = 0, lt = 0;
    status = H_MAXITER;
    int centring = -1;      /* centring steps left once converged; -1 before */
    if (centre_steps < 0)
        centre_steps = 0;
    for (int it = 0; it <= MAX_ITER + centre_steps; it++) {
        schur_op(c, z, hrx);                              /* -Gt(z) = 𝒜(z) */
        for (int i = 0; i < nv; i++)
            rx[i] = hrx[i] - tau * cvec[i];
        double resx = sqrt(dotv(nv, rx, rx)) / tau;
        schur_adj(c, x, hrz);                             /* G(x) + s = -𝒜*(x) + s */
        for (size_t i = 0; i < nz; i++) {
            hrz[i] = -hrz[i] + sv[i];
            rz[i] = hrz[i] - tau * h[i];
        }
        double resz = sqrt(dotv(nz, rz, rz)) / tau;
        double cxv = x[nv - 1], hz = dotv(nz, h, z);
        double rt = kappa + cxv + hz;
        double pcost = cxv / tau, dcost = -hz / tau;
        int has_gap = 1;
        double relgap = 0.0;
        if (pcost < 0)
            relgap = gap / -pcost;
        else if (dcost > 0)
            relgap = gap / dcost;
        else
            has_gap = 0;
        double pres = resz / resz0, dres = resx / resx0;
        if (!isfinite(pres) || !isfinite(dres) || !isfinite(gap)) {
            status = H_NUMERIC;
            goto done;
        }
        int met = pres <= PTOL && dres <= DTOL && has_gap && relgap <= RELTOL;
        if (centring > 0)
            centring--;                             /* a centring step was taken */
        else if (centring < 0 && met && centre_steps > 0)
            centring = centre_steps;                /* converged: centre before returning */
        if (centring == 0 || (centring < 0 && met)) {
            for (int i = 0; i < nv; i++)
                y_out[i] = x[i] / tau;
            *iterations = it;
            status = H_OK;
            goto done;
        }
        if (pres <= PTOL && dres <= DTOL_OK && has_gap && relgap <= RELTOL_OK) {
            /* good enough, kept in case the method fails before RELTOL */
            for (int i = 0; i < nv; i++)
                y_out[i] = x[i] / tau;
            *iterations = it;
            saved = 1;
            /* stagnant near the optimum (the dual residual stuck above DTOL, the gap no
             * longer falling): this point is as good as the next ones */
            if (STALL_OK > 0 && it >= STALL_OK && ok_gap[it - STALL_OK] >= 0.0
                && relgap > 0.5 * ok_gap[it - STALL_OK] && dres > 0.5 * ok_dres[it - STALL_OK]) {
                status = H_OK;
                goto done;
            }
            ok_gap[it] = relgap;
            ok_dres[it] = dres;
        }
        if (hz < 0 && sqrt(dotv(nv, hrx, hrx)) / resx0 / -hz <= INFTOL) {
            status = H_INFEASIBLE;
            goto done;
        }
        if (cxv < 0 && sqrt(dotv(nz, hrz, hrz)) / resz0 / -cxv <= INFTOL) {
            status = H_INFEASIBLE;
            goto done;
        }
        if (it == MAX_ITER && centring < 0)
            break;
        if (has_gap) {
            hist[nh++] = relgap;
            if (it >= STALL_FROM && relgap > 100 * RELTOL && nh > STALL
                && relgap > 0.5 * hist[nh - 1 - STALL]) {
                status = H_STALL;
                goto done;
            }
        }
        if (it == 0) {
            if (!scaling(M, s, sv, z, r, rti, lam)) {
                status = H_SCALING;
                goto done;
            }
            dg = sqrt(kappa / tau);
            dgi = sqrt(tau / kappa);
            lt = sqrt(tau * kappa);
        }
        set_U(c, rti);
        if (!schur_factor(c)) {
            status = H_SINGULAR;
            goto done;
        }
        for (int k = 0; k < M; k++)
            for (int i = 0; i < s; i++)
                for (int j = 0; j < s; j++)
                    BLK(lsum, k, s)[i * s + j] = lam[k * s + i] + lam[k * s + j];
        for (int i = 0; i < nv; i++)
            tmpv[i] = -cvec[i];
        schur_kkt_solve(c, rti, tmpv, h, x1, z1);
        if (c->failed) {
            status = H_SINGULAR;
            goto done;
        }
        for (int i = 0; i < nv; i++)
            x1[i] *= dgi;
        for (size_t i = 0; i < nz; i++)
            z1[i] *= dgi;
        {
            double T[MAXS * MAXS];
            for (int k = 0; k < M; k++) {
                mtm(s, s, s, BLK(rti, k, s), BLK(h, k, s), T);
                mm(s, s, s, T, BLK(rti, k, s), BLK(th, k, s));
            }
        }
        F6 f = {c, r, rti, lsum, x1, z1, th, dgi, lt, 1.0 + dotv(nz, z1, z1)};
        double l2sum = 0.0;
        for (int i = 0; i < M * s; i++)
            l2sum += lam[i] * lam[i];
        double mu = (l2sum + lt * lt) / (M * s + 1);
        double sigma = 0.0, step = 1.0, dtau = 0.0, dkappa = 0.0, wkappa3 = 0.0;
        int first_pass = 0;
        if (centring > 0) {
            /* a pure centring step: no predictor (its direction would only set σ and the
             * second-order term, both fixed here) */
            sigma = 1.0;
            memset(ws3, 0, sizeof(double) * nz);
            first_pass = 1;
        }
        for (int pass = first_pass; pass < 2; pass++) {
            memset(bs, 0, sizeof(double) * nz);
            for (int k = 0; k < M; k++)
                for (int i = 0; i < s; i++)
                    BLK(bs, k, s)[i * s + i] = lam[k * s + i] * lam[k * s + i];
            double bk = lt * lt;
            if (pass == 1) {
                for (size_t i = 0; i < nz; i++)
                    bs[i] += ws3[i];
                for (int k = 0; k < M; k++)
                    for (int i = 0; i < s; i++)
                        BLK(bs, k, s)[i * s + i] -= sigma * mu;
                bk += wkappa3 - sigma * mu;
            }
            for (int i = 0; i < nv; i++)
                tmpv[i] = (1.0 - sigma) * rx[i];
            for (size_t i = 0; i < nz; i++)
                dss[i] = (1.0 - sigma) * rz[i];
            f6(&f, tmpv, dss, (1.0 - sigma) * rt, bs, bk, dx, dz, &dtau, ds, &dkappa);
            if (c->failed) {
                status = H_SINGULAR;
                goto done;
            }
            if (pass == 0) {
                double T1[MAXS * MAXS], T2[MAXS * MAXS];
                for (int k = 0; k < M; k++) {
                    mm(s, s, s, BLK(ds, k, s), BLK(dz, k, s), T1);
                    mm(s, s, s, BLK(dz, k, s), BLK(ds, k, s), T2);
                    for (int i = 0; i < s * s; i++)
                        BLK(ws3, k, s)[i] = 0.5 * (T1[i] + T2[i]);
                }
                wkappa3 = dtau * dkappa;
            }
            for (int k = 0; k < M; k++)
                for (int i = 0; i < s; i++)
                    for (int j = 0; j < s; j++) {
                        double isq = 1.0 / sqrt(lam[k * s + i] * lam[k * s + j]);
                        size_t o = (size_t)k * s * s;
                        dss[o + i * s + j] = 0.5 * (ds[o + i * s + j] + ds[o + j * s + i]) * isq;
                        dzs[o + i * s + j] = 0.5 * (dz[o + i * s + j] + dz[o + j * s + i]) * isq;
                    }
            if (pass == 0) {
                if (!max_step(M, s, dss, &ts) || !max_step(M, s, dzs, &tz)) {
                    status = H_EIG;
                    goto done;
                }
            } else {
                ts = -INFINITY;
                tz = -INFINITY;
                for (int k = 0; k < M; k++) {
                    if (!eigh(s, BLK(dss, k, s), sigs + k * s, BLK(Qs, k, s))
                        || !eigh(s, BLK(dzs, k, s), sigz + k * s, BLK(Qz, k, s))) {
                        status = H_EIG;
                        goto done;
                    }
                    for (int i = 0; i < s; i++) {
                        ts = fmax(ts, -sigs[k * s + i]);
                        tz = fmax(tz, -sigz[k * s + i]);
                    }
                }
            }
            double tt = -dtau / lt, tk = -dkappa / lt;
            double tmax = fmax(fmax(fmax(0.0, ts), fmax(tz, tt)), tk);
            step = tmax == 0.0 ? 1.0 : fmin(1.0, (pass == 0 ? 1.0 : STEP) / tmax);
            if (pass == 0) {
                sigma = 1.0;
                for (int e = 0; e < EXPON; e++)
                    sigma *= 1.0 - step;
            }
            if (pass == 1) {
                /* the scaling update (conelp's update_scaling) */
                for (int i = 0; i < nv; i++)
                    x[i] += step * dx[i];
                double Ls_[MAXS * MAXS], Lz_[MAXS * MAXS], A[MAXS * MAXS], Uu[MAXS * MAXS];
                double Vv[MAXS * MAXS], T[MAXS * MAXS], lk[MAXS];
                for (int k = 0; k < M; k++) {
                    for (int i = 0; i < s; i++) {
                        double sq = sqrt(lam[k * s + i]);
                        for (int j = 0; j < s; j++) {
                            double as = 1.0 + step * sigs[k * s + j];
                            double az = 1.0 + step * sigz[k * s + j];
                            if (!(as > 0) || !(az > 0)) {
                                status = H_CONE;
                                goto done;
                            }
                            Ls_[i * s + j] = sq * BLK(Qs, k, s)[i * s + j] * sqrt(as);
                            Lz_[i * s + j] = sq * BLK(Qz, k, s)[i * s + j] * sqrt(az);
                        }
                    }
                    double *rk = BLK(r, k, s), *tk2 = BLK(rti, k, s);
                    mm(s, s, s, rk, Ls_, T);
                    memcpy(rk, T, sizeof(double) * s * s);
                    mm(s, s, s, tk2, Lz_, T);
                    memcpy(tk2, T, sizeof(double) * s * s);
                    mtm(s, s, s, Lz_, Ls_, A);
                    if (!jacobi_svd(s, A, Uu, lk, Vv)) {
                        status = H_SVD;
                        goto done;
                    }
                    mm(s, s, s, rk, Vv, T);           /* r V (= r Vt') */
                    for (int i = 0; i < s; i++)
                        for (int j = 0; j < s; j++)
                            rk[i * s + j] = T[i * s + j] / sqrt(lk[j]);
                    mm(s, s, s, tk2, Uu, T);
                    for (int i = 0; i < s; i++)
                        for (int j = 0; j < s; j++)
                            tk2[i * s + j] = T[i * s + j] / sqrt(lk[j]);
                    for (int i = 0; i < s; i++)
                        lam[k * s + i] = lk[i];
                }
                dg *= sqrt(1.0 - step * tk) / sqrt(1.0 - step * tt);
                dgi = 1.0 / dg;
                lt *= sqrt(1.0 - step * tt) * sqrt(1.0 - step * tk);
                for (int k = 0; k < M; k++) {
                    double *rk = BLK(r, k, s), *tk2 = BLK(rti, k, s);
                    for (int i = 0; i < s; i++)
                        for (int j = 0; j <= i; j++) {
                            double a1 = 0.0, a2 = 0.0;
                            for (int m = 0; m < s; m++) {
                                a1 += rk[i * s + m] * lam[k * s + m] * rk[j * s + m];
                                a2 += tk2[i * s + m] * lam[k * s + m] * tk2[j * s + m];
                            }
                            BLK(sv, k, s)[i * s + j] = BLK(sv, k, s)[j * s + i] = a1;
                            BLK(z, k, s)[i * s + j] = BLK(z, k, s)[j * s + i] = a2;
                        }
                }
                kappa = lt / dgi;
                tau = lt * dgi;
                double l2 = 0.0;
                for (int i = 0; i < M * s; i++)
                    l2 += lam[i] * lam[i];
                gap = (sqrt(l2) / tau) * (sqrt(l2) / tau);
                if (!all_finite(nv, x) || !isfinite(gap)) {
                    status = H_NUMERIC;
                    goto done;
                }
            }
        }
    }
done:
    free(cgmem);
    free(fmem);
    free(mem);
    if (status != H_OK && status != H_INFEASIBLE && status != H_MEMORY && saved)
        status = H_OK;      /* the last point within RELTOL_OK */
    return status;
}
