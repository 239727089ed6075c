/* The block Cholesky of the Schur complement on BLAS and LAPACK, and its solves, in one
 * precision: _chains.c includes this file once per precision, with REAL the element type and
 * SFX(name) the precision's names (name_d, name_f).
 *
 * The blocks of H couple P_k only with P_{k±1} (mod M). With M >= 4 the blocks 0 and
 * h = M/2 are the separators: the chains 1..h-1 and h+1..M-1 are eliminated independently
 * (on two threads when c->threads > 1: the same operations, the same result), each filling
 * only the rows of its two separators, and the separators' 2np×2np system is factored last.
 * With M < 4 there is one chain, 0..M-2, and one separator, M-1. Row-major blocks are the
 * column-major transposes BLAS sees: the row-major lower factor L is LAPACK's upper U = L'
 * ('U' below), X = B L^{-T} is X' = L^{-1} B' (trsm 'L', 'U', 'T'), S -= A A' on row-major
 * lower triangles is syrk 'U', 'T' on the column-major views, and C = -A B' (row-major) is
 * gemm 'T', 'N' on B and A. */

typedef void (*SFX(gemm_t))(const char *, const char *, const int *, const int *, const int *,
                            const REAL *, const REAL *, const int *, const REAL *, const int *,
                            const REAL *, REAL *, const int *);
typedef void (*SFX(syrk_t))(const char *, const char *, const int *, const int *, const REAL *,
                            const REAL *, const int *, const REAL *, REAL *, const int *);
typedef void (*SFX(trsm_t))(const char *, const char *, const char *, const char *, const int *,
                            const int *, const REAL *, const REAL *, const int *, REAL *,
                            const int *);
typedef void (*SFX(potrf_t))(const char *, const int *, REAL *, const int *, int *);
typedef void (*SFX(gemv_t))(const char *, const int *, const int *, const REAL *, const REAL *,
                            const int *, const REAL *, const int *, const REAL *, REAL *,
                            const int *);
typedef void (*SFX(trsv_t))(const char *, const char *, const char *, const int *, const REAL *,
                            const int *, REAL *, const int *);

/* the caller's routines in this precision (all set, or all NULL) */
static struct {
    SFX(gemm_t) gemm;
    SFX(syrk_t) syrk;
    SFX(trsm_t) trsm;
    SFX(potrf_t) potrf;
    SFX(gemv_t) gemv;
    SFX(trsv_t) trsv;
} SFX(bl);

/* set this precision's routines from fn[0..5] (gemm, syrk, trsm, potrf, gemv, trsv): all of
 * them, or none when any is NULL; whether they are set */
static int SFX(set_routines)(void *const *fn)
{
    int all = fn != NULL;
    for (int i = 0; all && i < 6; i++)
        all = fn[i] != NULL;
    SFX(bl).gemm = all ? (SFX(gemm_t))fn[0] : NULL;
    SFX(bl).syrk = all ? (SFX(syrk_t))fn[1] : NULL;
    SFX(bl).trsm = all ? (SFX(trsm_t))fn[2] : NULL;
    SFX(bl).potrf = all ? (SFX(potrf_t))fn[3] : NULL;
    SFX(bl).gemv = all ? (SFX(gemv_t))fn[4] : NULL;
    SFX(bl).trsv = all ? (SFX(trsv_t))fn[5] : NULL;
    return all;
}

typedef struct {
    Ctx *c;
    SFX(Fac) *f;
    const REAL *OT;             /* H[k][k+1] (row-major), k = 0..M-1 */
    REAL *Ls;                   /* out: L[k+1][k]; a chain's last block: L[G][k] */
    int b0, len, F, G;          /* blocks b0..b0+len-1, fill separator F, end separator G */
    REAL *SF, *SG, *SGF;        /* out: -Σ L[F][k] L[F][k]', -L[G] L[G]', -L[G] L[F]' */
    REAL *E, *RHS;              /* scratch: np², 2np² */
    const REAL *r;              /* solves: the right-hand side */
    REAL *y, *x, *tF, *tG;      /* solves: y = L⁻¹r on the chain; tF, tG its separators' */
    int ok;
} SFX(Chain);

typedef void (*SFX(task_fn))(SFX(Chain) *);

#ifdef MRD_PTHREADS
typedef struct {
    SFX(task_fn) fn;
    SFX(Chain) *ch;
} SFX(Task);

static void *SFX(task_main)(void *p)
{
    SFX(Task) *t = (SFX(Task) *)p;
    t->fn(t->ch);
    return NULL;
}
#endif

/* fn on both chains: the second on its own thread when threads > 1 */
static void SFX(on_chains)(int threads, SFX(task_fn) fn, SFX(Chain) *a, SFX(Chain) *b)
{
#ifdef MRD_PTHREADS
    if (threads > 1) {
        pthread_t th;
        SFX(Task) t = {fn, b};
        if (pthread_create(&th, NULL, SFX(task_main), &t) == 0) {
            fn(a);
            pthread_join(th, NULL);
            return;
        }
    }
#endif
    fn(a);
    fn(b);
}

static void SFX(zero_upper)(int n, REAL *A)
{
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++)
            A[i * n + j] = 0;
}

static void SFX(chain_factor)(SFX(Chain) *ch)
{
    const int n = ch->c->np, nn = n * n;
    const REAL one = 1, mone = -1, zero = 0;
    REAL *Hd = ch->f->Ld, *E = ch->E, *RHS = ch->RHS;
    int info = 0;
    memcpy(E, BLK(ch->OT, ch->F, n), sizeof(REAL) * nn);       /* H[F][b0] */
    memset(ch->SF, 0, sizeof(REAL) * nn);
    memset(ch->SG, 0, sizeof(REAL) * nn);
    memset(ch->SGF, 0, sizeof(REAL) * nn);
    ch->ok = 0;
    for (int i = 0; i < ch->len; i++) {
        int k = ch->b0 + i, last = i == ch->len - 1, one_sep = ch->F == ch->G;
        REAL *Dk = BLK(Hd, k, n);
        SFX(bl).potrf("U", &n, Dk, &n, &info);
        if (info)
            return;
        SFX(zero_upper)(n, Dk);
        const REAL *O = BLK(ch->OT, k, n);
        if (last && one_sep)                      /* H[G][k] joins the fill: G = F */
            for (int p = 0; p < n; p++)
                for (int q = 0; q < n; q++)
                    E[p * n + q] += O[q * n + p];
        /* [L[F][k] | L[k+1][k]] = L_k^{-1} [E' | O_k'] in one trsm */
        const int two = last && one_sep ? n : 2 * n;
        memcpy(RHS, E, sizeof(REAL) * nn);
        if (two == 2 * n)
            for (int p = 0; p < n; p++)           /* O_k = H[k+1][k] (row-major) */
                for (int q = 0; q < n; q++)
                    RHS[nn + p * n + q] = O[q * n + p];
        SFX(bl).trsm("L", "U", "T", "N", &n, &two, &one, Dk, &n, RHS, &n);
        REAL *Lf = BLK(ch->f->Ll, k, n), *Lsk = BLK(ch->Ls, k, n);
        memcpy(Lf, RHS, sizeof(REAL) * nn);
        SFX(bl).syrk("U", "T", &n, &n, &mone, Lf, &n, &one, ch->SF, &n);
        if (two == n)
            continue;
        memcpy(Lsk, RHS + nn, sizeof(REAL) * nn);
        if (!last) {
            SFX(bl).syrk("U", "T", &n, &n, &mone, Lsk, &n, &one, BLK(Hd, k + 1, n), &n);
            SFX(bl).gemm("T", "N", &n, &n, &n, &mone, Lsk, &n, Lf, &n, &zero, E, &n);
        } else {
            SFX(bl).syrk("U", "T", &n, &n, &mone, Lsk, &n, &one, ch->SG, &n);
            SFX(bl).gemm("T", "N", &n, &n, &n, &mone, Lf, &n, Lsk, &n, &one, ch->SGF, &n);
        }
    }
    ch->ok = 1;
}

/* the block factor of H (f->Ld: its diagonal blocks, f->Ls: H[k][k+1], overwritten): Ld
 * (the chains' blocks), Ls, Ll (L[F][k]) and the separators' f->S; 0 when H is not found
 * positive definite */
MRD_INTERNAL int SFX(factor_chains)(Ctx *c, SFX(Fac) *f)
{
    const int M = c->M, n = c->np, nn = n * n;
    const int two = M >= 4, h = M / 2, ns = two ? 2 * n : n;
    REAL *mem = (REAL *)malloc(sizeof(REAL) * ((size_t)M * nn + 2 * 6 * (size_t)nn));
    if (!mem)
        return 0;
    SFX(Chain) ch[2];
    memset(ch, 0, sizeof(ch));
    for (int i = 0; i < 2; i++) {
        REAL *q = mem + (size_t)M * nn + (size_t)i * 6 * nn;
        ch[i].c = c;
        ch[i].f = f;
        ch[i].OT = f->Ls;
        ch[i].Ls = mem;
        ch[i].SF = q;
        ch[i].SG = q + nn;
        ch[i].SGF = q + 2 * nn;
        ch[i].E = q + 3 * nn;
        ch[i].RHS = q + 4 * nn;
    }
    if (two) {
        ch[0].b0 = 1, ch[0].len = h - 1, ch[0].F = 0, ch[0].G = h;
        ch[1].b0 = h + 1, ch[1].len = M - h - 1, ch[1].F = h, ch[1].G = 0;
        SFX(on_chains)(c->threads, SFX(chain_factor), &ch[0], &ch[1]);
    } else {
        ch[0].b0 = 0, ch[0].len = M - 1, ch[0].F = M - 1, ch[0].G = M - 1;
        SFX(chain_factor)(&ch[0]);
        ch[1].ok = 1;
    }
    int ok = ch[0].ok && ch[1].ok;
    if (ok) {
        /* the separators' system (row-major lower triangle): [0 h] or [M-1] */
        REAL *S = f->S;
        memset(S, 0, sizeof(REAL) * (size_t)ns * ns);
        const int sep[2] = {two ? 0 : M - 1, h};
        for (int a = 0; a < (two ? 2 : 1); a++) {
            const REAL *D = BLK(f->Ld, sep[a], n);
            /* the chain whose fill separator, and the one whose end separator, it is */
            const REAL *SF = ch[a].SF, *SG = two ? ch[1 - a].SG : NULL;
            for (int p = 0; p < n; p++)
                for (int q = 0; q <= p; q++)
                    S[(a * n + p) * ns + a * n + q] = D[p * n + q] + SF[p * n + q]
                                                      + (SG ? SG[p * n + q] : 0);
        }
        if (two)                                   /* H[h][0]: chain 0's SGF, chain 1's' */
            for (int p = 0; p < n; p++)
                for (int q = 0; q < n; q++)
                    S[(n + p) * ns + q] = ch[0].SGF[p * n + q] + ch[1].SGF[q * n + p];
        int info = 0;
        SFX(bl).potrf("U", &ns, S, &ns, &info);
        if (info)
            ok = 0;
        else
            SFX(zero_upper)(ns, S);
    }
    if (ok)
        memcpy(f->Ls, mem, sizeof(REAL) * (size_t)M * nn);
    free(mem);
    return ok;
}

static void SFX(chain_forward)(SFX(Chain) *ch)
{
    const SFX(Fac) *f = ch->f;
    const int n = ch->c->np, one_i = 1;
    const REAL one = 1, mone = -1;
    memset(ch->tF, 0, sizeof(REAL) * n);
    memset(ch->tG, 0, sizeof(REAL) * n);
    for (int i = 0; i < ch->len; i++) {
        int k = ch->b0 + i;
        REAL *yk = ch->y + (size_t)k * n;
        memcpy(yk, ch->r + (size_t)k * n, sizeof(REAL) * n);
        if (i > 0)                                      /* yk -= L[k][k-1] y_{k-1} */
            SFX(bl).gemv("T", &n, &n, &mone, BLK(f->Ls, k - 1, n), &n, yk - n, &one_i, &one,
                         yk, &one_i);
        SFX(bl).trsv("U", "T", "N", &n, BLK(f->Ld, k, n), &n, yk, &one_i);    /* L_k yk = t */
        SFX(bl).gemv("T", &n, &n, &one, BLK(f->Ll, k, n), &n, yk, &one_i, &one, ch->tF,
                     &one_i);
        if (i == ch->len - 1 && ch->F != ch->G)
            SFX(bl).gemv("T", &n, &n, &one, BLK(f->Ls, k, n), &n, yk, &one_i, &one, ch->tG,
                         &one_i);
    }
}

static void SFX(chain_back)(SFX(Chain) *ch)
{
    const SFX(Fac) *f = ch->f;
    const int n = ch->c->np, one_i = 1;
    const REAL one = 1, mone = -1;
    const REAL *xF = ch->x + (size_t)ch->F * n, *xG = ch->x + (size_t)ch->G * n;
    for (int i = ch->len - 1; i >= 0; i--) {
        int k = ch->b0 + i;
        REAL *xk = ch->x + (size_t)k * n;
        memcpy(xk, ch->y + (size_t)k * n, sizeof(REAL) * n);
        SFX(bl).gemv("N", &n, &n, &mone, BLK(f->Ll, k, n), &n, xF, &one_i, &one, xk, &one_i);
        if (i < ch->len - 1)
            SFX(bl).gemv("N", &n, &n, &mone, BLK(f->Ls, k, n), &n, xk + n, &one_i, &one, xk,
                         &one_i);
        else if (ch->F != ch->G)
            SFX(bl).gemv("N", &n, &n, &mone, BLK(f->Ls, k, n), &n, xG, &one_i, &one, xk,
                         &one_i);
        SFX(bl).trsv("U", "N", "N", &n, BLK(f->Ld, k, n), &n, xk, &one_i);
    }
}

/* x = (P part of H)⁻¹ r from factor_chains' factor (f->y: scratch) */
MRD_INTERNAL void SFX(solve_chains)(Ctx *c, SFX(Fac) *f, const REAL *r, REAL *x)
{
    const int M = c->M, n = c->np, one_i = 1;
    const int two = M >= 4, h = M / 2, ns = two ? 2 * n : n;
    REAL t[4 * (MAXS * (MAXS + 1) / 2)], xs[2 * (MAXS * (MAXS + 1) / 2)];
    SFX(Chain) ch[2];
    memset(ch, 0, sizeof(ch));
    for (int i = 0; i < 2; i++) {
        ch[i].c = c;
        ch[i].f = f;
        ch[i].r = r;
        ch[i].y = f->y;
        ch[i].x = x;
        ch[i].tF = t + 2 * i * n;
        ch[i].tG = t + (2 * i + 1) * n;
    }
    if (two) {
        ch[0].b0 = 1, ch[0].len = h - 1, ch[0].F = 0, ch[0].G = h;
        ch[1].b0 = h + 1, ch[1].len = M - h - 1, ch[1].F = h, ch[1].G = 0;
        SFX(on_chains)(c->threads, SFX(chain_forward), &ch[0], &ch[1]);
        for (int p = 0; p < n; p++) {
            xs[p] = r[p] - ch[0].tF[p] - ch[1].tG[p];
            xs[n + p] = r[(size_t)h * n + p] - ch[0].tG[p] - ch[1].tF[p];
        }
    } else {
        ch[0].b0 = 0, ch[0].len = M - 1, ch[0].F = M - 1, ch[0].G = M - 1;
        SFX(chain_forward)(&ch[0]);
        for (int p = 0; p < n; p++)
            xs[p] = r[(size_t)(M - 1) * n + p] - ch[0].tF[p];
    }
    SFX(bl).trsv("U", "T", "N", &ns, f->S, &ns, xs, &one_i);
    SFX(bl).trsv("U", "N", "N", &ns, f->S, &ns, xs, &one_i);
    if (two) {
        memcpy(x, xs, sizeof(REAL) * n);
        memcpy(x + (size_t)h * n, xs + n, sizeof(REAL) * n);
        SFX(on_chains)(c->threads, SFX(chain_back), &ch[0], &ch[1]);
    } else {
        memcpy(x + (size_t)(M - 1) * n, xs, sizeof(REAL) * n);
        SFX(chain_back)(&ch[0]);
    }
}
