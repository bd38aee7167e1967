/* The condensed QP's prediction, Hessian and gradient (wbc/mpc/condensed.py), by the backward
 * recursion over the horizon's steps instead of the dense product G^T Q G.
 *
 * With x_{k+1} = A_k x_k + B_k u_k + c_k from x0, the prediction of x_{k+1} is
 * [G_k, h_k] = A_k [G_{k-1}, h_{k-1}] + [B_k's columns, c_k] (step k's columns of B_k; later steps'
 * columns stay zero). The cost's weight carried back to step j is
 *     W_{N-1} = Q,  W_j = Q + A_{j+1}^T W_{j+1} A_{j+1},
 * so that a variable a of step s_a and a variable b of step s_b >= s_a have
 *     (G^T Q G)_{ab} = G_{s_b}[:, a]^T W_{s_b} B_{s_b}[:, b],
 * and with lambda_{N-1} = Q e_N, lambda_j = Q e_{j+1} + A_{j+1}^T lambda_{j+1} (e_k = x_k - x_ref_k)
 *     (G^T Q e)_b = B_{s_b}[:, b]^T lambda_{s_b}.
 * O(N nx^3 + n^2 nx) operations instead of O(N nx n^2). Row-major arrays throughout. */

#include <stddef.h>
#include <string.h>

/* N steps, nx states, n stance variables, nu forces of all feet per step;
 * ends (N + 1): step k's variables are [ends[k], ends[k + 1]); cols (n): each variable's column
 * among step k's nu force components;
 * A (N, nx, nx), B (N, nx, nu), c (N, nx), step k's at A + k sa, B + k sb, c + k sc (the steps' rows of
 * one array, as the generated zero-order hold writes them, or arrays of their own), x0 (nx), q (nx),
 * xref (N, nx);
 * unom (N, nu): the nominal forces, r their weight, s the forces' scale;
 * out: G (N, nx, n; zeroed by the caller once: step k's columns from ends[k + 1] on are not written),
 * h (N, nx), H (n, n) = 2 s^2 (G^T Q G + r I) (both triangles),
 * gq (n) = 2 s (G^T Q (h - xref) - r unom's stance entries);
 * work: 2 nx^2 + 2 nx + nx n doubles. */
void mpc_condense(int N, int nx, int n, int nu, const long *ends, const long *cols, const double *A,
                  const double *B, const double *c, long sa, long sb, long sc, const double *x0, const double *q,
                  const double *xref, const double *unom, double r, double s, double *G, double *h, double *H,
                  double *gq, double *work) {
    double *W = work;              /* nx x nx */
    double *T = W + nx * nx;       /* nx x nx: W A */
    double *lam = T + nx * nx;     /* nx */
    double *tmp = lam + nx;        /* nx */
    double *WB = tmp + nx;         /* (this step's variables) x nx */
    /* forward: the prediction */
    for (int k = 0; k < N; ++k) {
        const double *Ak = A + (size_t)k * sa;
        double *Gk = G + (size_t)k * nx * n;
        double *hk = h + (size_t)k * nx;
        int lo = (int)ends[k], hi = (int)ends[k + 1];
        for (int i = 0; i < nx; ++i) {
            double *row = Gk + (size_t)i * n;
            for (int j = 0; j < lo; ++j) row[j] = 0.0;
            double acc = 0.0;
            if (k == 0) {
                for (int l = 0; l < nx; ++l) acc += Ak[i * nx + l] * x0[l];
            } else {
                const double *Gp = G + (size_t)(k - 1) * nx * n;
                const double *hp = h + (size_t)(k - 1) * nx;
                for (int l = 0; l < nx; ++l) {
                    double a = Ak[i * nx + l];
                    if (a == 0.0) continue; /* A is two-thirds zeros */
                    const double *prow = Gp + (size_t)l * n;
                    for (int j = 0; j < lo; ++j) row[j] += a * prow[j];
                    acc += a * hp[l];
                }
            }
            hk[i] = acc + c[(size_t)k * sc + i];
            const double *Bi = B + (size_t)k * sb + (size_t)i * nu;
            for (int j = lo; j < hi; ++j) row[j] = Bi[cols[j]];
            /* row[hi:] (later steps' variables) is zero and left so: G is zeroed when made, for one
             * layout (ends) */
        }
    }
    /* backward: W_j and lambda_j, and H's columns / g's entries of step j */
    for (int j = N - 1; j >= 0; --j) {
        const double *ej = xref + (size_t)j * nx; /* e_{j+1} = h_j + G_j u - xref_j: its free part */
        if (j == N - 1) {
            memset(W, 0, sizeof(double) * nx * nx);
            for (int i = 0; i < nx; ++i) {
                W[i * nx + i] = q[i];
                lam[i] = q[i] * (h[(size_t)j * nx + i] - ej[i]);
            }
        } else {
            const double *An = A + (size_t)(j + 1) * sa;
            /* T = W A_{j+1}; W = Q + A_{j+1}^T T (loops in axpy order: contiguous, vectorisable) */
            memset(T, 0, sizeof(double) * nx * nx);
            for (int i = 0; i < nx; ++i)
                for (int m = 0; m < nx; ++m) {
                    double w = W[i * nx + m];
                    const double *arow = An + m * nx;
                    double *trow = T + i * nx;
                    for (int l = 0; l < nx; ++l) trow[l] += w * arow[l];
                }
            memset(W, 0, sizeof(double) * nx * nx);
            for (int m = 0; m < nx; ++m)
                for (int i = 0; i < nx; ++i) {
                    double a = An[m * nx + i];
                    if (a == 0.0) continue;
                    const double *trow = T + m * nx;
                    double *wrow = W + i * nx;
                    for (int l = 0; l < nx; ++l) wrow[l] += a * trow[l];
                }
            for (int i = 0; i < nx; ++i) W[i * nx + i] += q[i];
            /* lambda = Q e_{j+1} + A_{j+1}^T lambda */
            for (int i = 0; i < nx; ++i) {
                double acc = 0.0;
                for (int m = 0; m < nx; ++m) acc += An[m * nx + i] * lam[m];
                tmp[i] = acc;
            }
            for (int i = 0; i < nx; ++i) lam[i] = tmp[i] + q[i] * (h[(size_t)j * nx + i] - ej[i]);
        }
        int lo = (int)ends[j], hi = (int)ends[j + 1];
        if (hi == lo) continue;
        const double *Gj = G + (size_t)j * nx * n;
        /* WB[b] = (W B_j)[:, b] for step j's variables b (row b - lo; W symmetric), then H's row b:
         * H[b, a] = WB[b] . G_j[:, a] for a < hi (the steps up to j), the inner loops over a
         * contiguous and long (vectorised); the upper triangle by symmetry */
        int w = hi - lo;
        for (int b = 0; b < w; ++b) {
            double *wb = WB + (size_t)b * nx;
            for (int i = 0; i < nx; ++i) wb[i] = 0.0;
            for (int m = 0; m < nx; ++m) {
                double gm = Gj[(size_t)m * n + lo + b];
                if (gm == 0.0) continue;
                const double *wrow = W + m * nx;
                for (int i = 0; i < nx; ++i) wb[i] += gm * wrow[i];
            }
            double acc = 0.0;
            for (int m = 0; m < nx; ++m) acc += Gj[(size_t)m * n + lo + b] * lam[m];
            gq[lo + b] = (2.0 * s) * (acc - r * unom[(size_t)j * nu + cols[lo + b]]);
        }
        double s2 = 2.0 * s * s;
        for (int b = 0; b < w; ++b) {
            double *hrow = H + (size_t)(lo + b) * n;
            const double *wb = WB + (size_t)b * nx;
            for (int a = 0; a < hi; ++a) hrow[a] = 0.0;
            for (int m = 0; m < nx; ++m) {
                double v = wb[m];
                const double *grow = Gj + (size_t)m * n;
                for (int a = 0; a < hi; ++a) hrow[a] += v * grow[a];
            }
            for (int a = 0; a < hi; ++a) hrow[a] *= s2;
            hrow[lo + b] += s2 * r;
        }
        /* the step's own block: symmetric up to rounding, made exactly so (its lower triangle); the
         * blocks of earlier steps' rows mirrored */
        for (int b = 0; b < w; ++b)
            for (int a = b + 1; a < w; ++a) H[(size_t)(lo + a) * n + lo + b] = H[(size_t)(lo + b) * n + lo + a];
        for (int b = lo; b < hi; ++b)
            for (int a = 0; a < lo; ++a) H[(size_t)a * n + b] = H[(size_t)b * n + a];
    }
}

/* The condensed QP's rows in the scaled variables, ProxSuite's layout: for each of the count stance
 * blocks (step steps[b], foot feet[b]) its rpf rows (the npyr pyramid faces, then the na actuator
 * rows of act[step, foot]) over its nc columns, each row divided by its norm; then one row per block
 * picking its normal force. C (count * rpf + count, count * nc): its blocks' entries are written, the
 * rest left as it is (zeroed by the caller once: the same entries every call); lower and upper
 * (count * rpf) are the rows' bounds divided by s times the row's norm (pyramid: -inf and 0). */
void mpc_rows(int count, int rpf, int npyr, int nc, int na, int n_feet, const long *steps, const long *feet,
              const double *pyr, const double *act, const double *act_lo, const double *act_hi, double s,
              double neg_inf, double *C, double *lower, double *upper) {
    int n = count * nc, m = count * rpf;
    for (int b = 0; b < count; ++b) {
        for (int r = 0; r < rpf; ++r) {
            const double *src;
            double lo, hi;
            if (r < npyr) {
                src = pyr + r * nc;
                lo = neg_inf;
                hi = 0.0;
            } else {
                size_t at = ((size_t)steps[b] * n_feet + feet[b]) * na + (r - npyr);
                src = act + at * nc;
                lo = act_lo[at];
                hi = act_hi[at];
            }
            double norm = 0.0;
            for (int j = 0; j < nc; ++j) norm += src[j] * src[j];
            norm = __builtin_sqrt(norm);
            double *row = C + (size_t)(b * rpf + r) * n + b * nc;
            for (int j = 0; j < nc; ++j) row[j] = src[j] / norm;
            lower[b * rpf + r] = lo / (s * norm);
            upper[b * rpf + r] = hi / (s * norm);
        }
        C[(size_t)(m + b) * n + b * nc + nc - 1] = 1.0;
    }
}
