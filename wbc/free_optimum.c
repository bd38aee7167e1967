/* The whole-body QP's optimum when no inequality row binds (wbc/free_optimum.py loads it;
 * tests/test_free_optimum.py checks it against ProxSuite).
 *
 *   min 1/2 z^T H z + g^T z   s.t.  A z = b,  l <= C z <= u      (H positive definite)
 *
 * fo_solve computes the optimum under the equalities alone (H = L L^T by Cholesky; with
 * equalities, Y = L^-1 A^T, the Schur complement S = Y^T Y = A H^-1 A^T by Cholesky, the
 * multipliers lam = -S^-1 (b + A H^-1 g), z = -H^-1 (g + A^T lam)) and returns 1 when every
 * inequality row holds there (l <= C z <= u, no tolerance): the problem is strictly convex, so that
 * point is its optimum, exactly (to rounding), with zero multipliers on the rows. It returns 0 when
 * a row is violated (z is then the equality-constrained point, not the QP's optimum) and -1 when H or
 * S is not numerically positive definite (a pivot <= 1e-14 of the largest diagonal entry) or z is
 * not finite.
 * Matrices row-major; work holds n*n + n*ne + ne*ne + n + ne doubles. */
#include <math.h>
#include <stdlib.h>

/* lower-triangular Cholesky of the n x n row-major a into l (its upper part left unread) */
static int cholesky(int n, const double *a, double *l) {
  double top = 0.0;
  for (int i = 0; i < n; i++) top = fmax(top, fabs(a[i * n + i]));
  double floor = 1e-14 * top;
  for (int i = 0; i < n; i++) {
    for (int j = 0; j <= i; j++) {
      double s = a[i * n + j];
      for (int k = 0; k < j; k++) s -= l[i * n + k] * l[j * n + k];
      if (i == j) {
        if (!(s > floor)) return -1;
        l[i * n + i] = sqrt(s);
      } else {
        l[i * n + j] = s / l[j * n + j];
      }
    }
  }
  return 0;
}

/* x <- L^-1 x */
static void forward(int n, const double *l, double *x) {
  for (int i = 0; i < n; i++) {
    double s = x[i];
    for (int k = 0; k < i; k++) s -= l[i * n + k] * x[k];
    x[i] = s / l[i * n + i];
  }
}

/* x <- L^-T x */
static void backward(int n, const double *l, double *x) {
  for (int i = n - 1; i >= 0; i--) {
    double s = x[i];
    for (int k = i + 1; k < n; k++) s -= l[k * n + i] * x[k];
    x[i] = s / l[i * n + i];
  }
}

int fo_solve(int n, int ne, int ni, const double *H, const double *g, const double *A, const double *b,
             const double *C, const double *lo, const double *hi, double *work, double *z) {
  double *L = work, *Y = L + n * n, *S = Y + n * ne, *w = S + ne * ne, *lam = w + n;
  if (cholesky(n, H, L)) return -1;
  for (int i = 0; i < n; i++) w[i] = g[i];
  forward(n, L, w); /* w = L^-1 g */
  if (ne > 0) {
    /* Y's column e = L^-1 A[e]^T, kept as rows of Y (Y + e * n) */
    for (int e = 0; e < ne; e++) {
      double *y = Y + e * n;
      for (int i = 0; i < n; i++) y[i] = A[e * n + i];
      forward(n, L, y);
    }
    for (int e = 0; e < ne; e++) {
      for (int f = 0; f <= e; f++) {
        double s = 0.0;
        for (int i = 0; i < n; i++) s += Y[e * n + i] * Y[f * n + i];
        S[e * ne + f] = s;
        S[f * ne + e] = s;
      }
      double r = b[e]; /* b + A H^-1 g = b + Y^T w */
      for (int i = 0; i < n; i++) r += Y[e * n + i] * w[i];
      lam[e] = -r;
    }
    double *Ls = S; /* factored in place: cholesky reads a[i][j] (j <= i) before writing l[i][j] */
    if (cholesky(ne, S, Ls)) return -1;
    forward(ne, Ls, lam);
    backward(ne, Ls, lam); /* lam = -S^-1 (b + A H^-1 g) */
    for (int e = 0; e < ne; e++)
      for (int i = 0; i < n; i++) w[i] += Y[e * n + i] * lam[e]; /* L^-1 (g + A^T lam) */
  }
  for (int i = 0; i < n; i++) z[i] = -w[i];
  backward(n, L, z);
  for (int i = 0; i < n; i++)
    if (!isfinite(z[i])) return -1; /* a NaN or inf in g or b */
  for (int r = 0; r < ni; r++) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += C[r * n + i] * z[i];
    if (!(s >= lo[r] && s <= hi[r])) return 0;
  }
  return 1;
}

/* One problem bound by address (fo_new), solved per call with one argument (fo_call): fo_solve,
 * then on success x = T z + t, or x = D z when T is NULL (wbc/compiled_qp.py CompiledAssembly.expand,
 * the solver's variables to x = [a, f, u] in SI units). */
typedef struct {
  int n, ne, ni, nx;
  const double *H, *g, *A, *b, *C, *lo, *hi, *T, *t, *D;
  double *work, *z, *x;
} fo_ctx;

void *fo_new(const int *sizes, const double **arrays, double *work, double *z, double *x) {
  fo_ctx *c = (fo_ctx *)calloc(1, sizeof(fo_ctx));
  if (!c) return NULL;
  c->n = sizes[0];
  c->ne = sizes[1];
  c->ni = sizes[2];
  c->nx = sizes[3];
  c->H = arrays[0];
  c->g = arrays[1];
  c->A = arrays[2];
  c->b = arrays[3];
  c->C = arrays[4];
  c->lo = arrays[5];
  c->hi = arrays[6];
  c->T = arrays[7];
  c->t = arrays[8];
  c->D = arrays[9];
  c->work = work;
  c->z = z;
  c->x = x;
  return c;
}

void fo_free(void *ctx) { free(ctx); }

int fo_call(void *ctx) {
  fo_ctx *c = (fo_ctx *)ctx;
  int ok = fo_solve(c->n, c->ne, c->ni, c->H, c->g, c->A, c->b, c->C, c->lo, c->hi, c->work, c->z);
  if (ok != 1) return ok;
  const double *z = c->z;
  if (c->T) {
    for (int r = 0; r < c->nx; r++) {
      double s = 0.0;
      for (int i = 0; i < c->n; i++) s += c->T[r * c->n + i] * z[i];
      c->x[r] = s + c->t[r];
    }
  } else {
    for (int r = 0; r < c->nx; r++) c->x[r] = z[r] * c->D[r];
  }
  return 1;
}
