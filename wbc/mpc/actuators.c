/* The legs' force maps (wbc/mpc/actuators.py, LegForceMap.from_terms) in one call: per foot, the
 * square system B_i X = [J_i^T | h_i] of its leg's joints and actuators, solved by Gaussian
 * elimination with partial pivoting (as LAPACK's dgesv, which the numpy path calls), then
 * matrix_i = -X[:, :3], offset_i = X[:, 3]. Row-major arrays throughout. */

#include <math.h>
#include <stddef.h>

/* n_feet feet of nj joints (and nj actuators) each; nv velocities, nu actuators;
 * joints, acts (n_feet, nj): each leg's velocity indices and actuator indices;
 * B (nv, nu) the actuation matrix with element strides sb0, sb1 (a transposed view), J (n_feet, 3, nv) the feet's world-aligned Jacobians, h (nv) the
 * bias forces; out: matrix (n_feet, nj, 3), offset (n_feet, nj); work: nj (nj + 4) doubles.
 * Returns 0, or 1 + the foot whose leg's matrix is singular (an exactly zero pivot). */
int mpc_leg_maps(int n_feet, int nj, int nv, long sb0, long sb1, const long *joints, const long *acts,
                 const double *B, const double *J, const double *h, double *matrix, double *offset, double *work) {
    const int w = nj + 4; /* the augmented system's row: nj entries of B_i, 3 of J_i^T, 1 of h_i */
    for (int f = 0; f < n_feet; ++f) {
        const long *jf = joints + (size_t)f * nj;
        const long *af = acts + (size_t)f * nj;
        const double *Jf = J + (size_t)f * 3 * nv;
        for (int r = 0; r < nj; ++r) {
            double *row = work + (size_t)r * w;
            for (int c = 0; c < nj; ++c) row[c] = B[jf[r] * sb0 + af[c] * sb1];
            for (int c = 0; c < 3; ++c) row[nj + c] = Jf[(size_t)c * nv + jf[r]];
            row[nj + 3] = h[jf[r]];
        }
        for (int k = 0; k < nj; ++k) {
            int p = k;
            for (int r = k + 1; r < nj; ++r)
                if (fabs(work[(size_t)r * w + k]) > fabs(work[(size_t)p * w + k])) p = r;
            if (work[(size_t)p * w + k] == 0.0) return 1 + f;
            if (p != k)
                for (int c = 0; c < w; ++c) {
                    double t = work[(size_t)k * w + c];
                    work[(size_t)k * w + c] = work[(size_t)p * w + c];
                    work[(size_t)p * w + c] = t;
                }
            const double *pk = work + (size_t)k * w;
            for (int r = k + 1; r < nj; ++r) {
                double *row = work + (size_t)r * w;
                double l = row[k] / pk[k];
                for (int c = k + 1; c < w; ++c) row[c] -= l * pk[c];
            }
        }
        for (int k = nj - 1; k >= 0; --k) {
            double *row = work + (size_t)k * w;
            for (int c = nj; c < w; ++c) {
                double s = row[c];
                for (int j = k + 1; j < nj; ++j) s -= row[j] * work[(size_t)j * w + c];
                row[c] = s / row[k];
            }
        }
        for (int r = 0; r < nj; ++r) {
            const double *row = work + (size_t)r * w;
            double *m = matrix + ((size_t)f * nj + r) * 3;
            for (int c = 0; c < 3; ++c) m[c] = -row[nj + c];
            offset[(size_t)f * nj + r] = row[nj + 3];
        }
    }
    return 0;
}
