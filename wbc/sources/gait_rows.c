/* The gait's rows of the on-ground generated contact plan (wbc/sources/gait_horizon.py, GeneratedPlan.rows)
 * in one call: the gait tables' columns interpolated at the steps' ends and midpoints and blended
 * (interpolate_into), and the midpoints' force columns replaced by the nominal forces held per node
 * interval on the plan's stance along the clock (wbc/sources/gait.py: GaitTable.stance_along,
 * GaitTable.step_nodes, GaitTable.held_forces, GaitMode._held_forces). The numpy path is the readable
 * reference; the arithmetic is its own, operation for operation, and contraction into fused
 * multiply-adds is off, so the rows are its rows bit for bit (tests/test_mpc.py). Row-major arrays. */

#pragma GCC optimize("fp-contract=off")

#include <math.h>
#include <stddef.h>

/* numpy's remainder(a, 1.0): fmod, moved into [0, 1) as Python's % does */
static double mod1(double a) {
    double m = fmod(a, 1.0);
    if (m != 0.0) {
        if (m < 0.0) m += 1.0;
    } else {
        m = 0.0;
    }
    return m;
}

/* One table of n nodes: its (n + 1, width) columns P (gait_horizon._columns) interpolated at phase ph
 * into out (width); returns the node interval holding ph and sets *s to the phase in nodes. */
static long interpolate(int n, int width, const double *P, double ph, double *s, double *out) {
    double x = mod1(ph) * n;
    long k = (long)x;
    if (k > n - 1) k = n - 1;
    double f = x - (double)k;
    const double *a = P + (size_t)k * width, *b = a + width;
    for (int j = 0; j < width; ++j) out[j] = a[j] * (1.0 - f) + b[j] * f;
    *s = x;
    return k;
}

/* GaitTable.step_nodes of one step: the interval k holding the midpoint (x in nodes), or the nearer
 * neighbour whose contact code is want where k's is not, then the farther one (unchanged if neither) */
static long step_node(int n, const long *codes, long k, double x, long want) {
    if (codes[k] == want) return k;
    long side = x - (double)k >= 0.5 ? 1 : -1;
    long c = ((k + side) % n + n) % n;
    if (codes[c] == want) return c;
    c = ((k - side) % n + n) % n;
    return codes[c] == want ? c : k;
}

/* N steps, nf feet, width = 12 + 6 nf columns (trunk_p, trunk_rotvec, trunk_v, feet_rel, forces);
 * params: the generated call's (PARAMS: [1] is dt); plan: its plan input (its first n_plan entries
 * PLAN_PARAMS: [0] the phase, [1] the period; then per foot the played schedule's touch-down phase, duty
 * and the contact now, > 0.5 in stance);
 * the tables lo (n_lo nodes, columns P_lo, contact codes codes_lo) and hi blended by w (P_hi NULL: lo
 * alone); out: rows (2 N + 1, width). */
void gait_rows(int N, int nf, int width, const double *params, const double *plan, int n_plan, double w, int n_lo,
               const double *P_lo, const long *codes_lo, int n_hi, const double *P_hi, const long *codes_hi,
               double *rows) {
    const double dt = params[1], phase = plan[0], period = plan[1];
    const double *touchdown = plan + n_plan, *duty = touchdown + nf, *contact = duty + nf;
    const double ratio = dt / period;
    const int force0 = width - 3 * nf;
    double hi_row[width > 0 ? width : 1];
    for (int j = 0; j < 2 * N + 1; ++j) {
        double e = j <= N ? (double)j : (double)(j - N - 1) + 0.5;
        double ph = phase + e * ratio;
        double *row = rows + (size_t)j * width;
        double s_lo, s_hi = 0.0;
        long k_lo = interpolate(n_lo, width, P_lo, ph, &s_lo, row), k_hi = 0;
        if (P_hi != NULL) {
            k_hi = interpolate(n_hi, width, P_hi, ph, &s_hi, hi_row);
            for (int c = 0; c < width; ++c) row[c] = (1.0 - w) * row[c] + w * hi_row[c];
        }
        if (j <= N) continue;
        /* a midpoint: the stance of its step (the measured contact at step 0), as one code */
        int k = j - N - 1;
        long want = 0;
        if (k == 0) {
            for (int i = 0; i < nf; ++i) want |= (long)(contact[i] > 0.5) << i;
        } else {
            double mid = phase + ((k + 0.5) * dt) / period;
            for (int i = 0; i < nf; ++i) want |= (long)(mod1(mid - touchdown[i]) < duty[i]) << i;
        }
        const double *f_lo = P_lo + (size_t)step_node(n_lo, codes_lo, k_lo, s_lo, want) * width + force0;
        if (P_hi == NULL) {
            for (int c = 0; c < 3 * nf; ++c) row[force0 + c] = f_lo[c];
        } else {
            const double *f_hi = P_hi + (size_t)step_node(n_hi, codes_hi, k_hi, s_hi, want) * width + force0;
            for (int c = 0; c < 3 * nf; ++c) row[force0 + c] = (1.0 - w) * f_lo[c] + w * f_hi[c];
        }
    }
}
