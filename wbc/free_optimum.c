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
 * a row is violated (z is then the equality-constrained point, not the QP's optimum), -1 when H is
 * not numerically positive definite (a pivot <= 1e-14 of the largest diagonal entry) or z is not
 * finite, -3 when S is not (dependent equalities).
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
    if (cholesky(ne, S, Ls)) return -3; /* dependent equalities: the active-set method sorts them */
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

/* ---- the dual active-set method (Goldfarb and Idnani 1983) for the problems where rows bind ----
 * From the unconstrained optimum x = -H^-1 g (dual feasible, every multiplier zero), the equalities
 * and then the most violated inequality row are added one at a time; a step that would make an
 * active row's multiplier negative drops that row instead. J = L^-T Q and the upper-triangular R
 * (J[:, :q]^T N = R for the q active normals N) are kept by Givens rotations. Each one-sided
 * constraint is n^T x >= b: row r's lower side (C[r], lo[r]), its upper side (-C[r], -hi[r]), an
 * equality e either sign of (A[e], b[e]) (added first, never dropped; one that depends on those
 * already active and holds is skipped as redundant). Returns 2 at the optimum (no
 * row violated by more than 1e-12 (1 + |bound|)), -2 when the problem is infeasible, a constraint
 * is linearly dependent on the active ones, or the iterations run out; x is then not the optimum.
 * work: n*n (L) + 2 n*n (J, R) + 6 n + (n + ne) doubles and ints, see gi_work_doubles. */
typedef struct {
  int n, ne, ni;
  const double *A, *b, *C, *lo, *hi;
} gi_problem;

/* constraint code k: k < 2 ni an inequality side (row k / 2, lower side when k is even), else the
 * equality (k - 2 ni) / 2 with the sign of its parity (odd: negated) */
static double gi_normal(const gi_problem *p, int k, double *nv) {
  int n = p->n;
  if (k < 2 * p->ni) {
    const double *row = p->C + (k / 2) * n;
    if (k % 2 == 0) {
      for (int i = 0; i < n; i++) nv[i] = row[i];
      return p->lo[k / 2];
    }
    for (int i = 0; i < n; i++) nv[i] = -row[i];
    return -p->hi[k / 2];
  }
  int e = (k - 2 * p->ni) / 2;
  const double *row = p->A + e * n;
  if ((k - 2 * p->ni) % 2 == 0) {
    for (int i = 0; i < n; i++) nv[i] = row[i];
    return p->b[e];
  }
  for (int i = 0; i < n; i++) nv[i] = -row[i];
  return -p->b[e];
}

static double dot(int n, const double *a, const double *b) {
  double s = 0.0;
  for (int i = 0; i < n; i++) s += a[i] * b[i];
  return s;
}

int gi_work_doubles(int n, int ne) { return 3 * n * n + 7 * n + 2 * ne + 2 * (n + ne); }

int gi_solve(int n, int ne, int ni, const double *H, const double *g, const double *A, const double *b,
             const double *C, const double *lo, const double *hi, double *work, double *x) {
  gi_problem p = {n, ne, ni, A, b, C, lo, hi};
  double *L = work, *J = L + n * n, *R = J + n * n, *d = R + n * n, *z = d + n, *r = z + n, *nv = r + n;
  double *u = nv + n, *tmp = u + n + ne; /* multipliers of the active constraints (and the new one) */
  int *active = (int *)(tmp + n + ne);   /* codes of the active constraints, then equality flags */
  int *eq_done = active + n;
  if (cholesky(n, H, L)) return -1;
  /* J = L^-T: column j is L^-T e_j */
  for (int j = 0; j < n; j++) {
    for (int i = 0; i < n; i++) tmp[i] = i == j ? 1.0 : 0.0;
    backward(n, L, tmp);
    for (int i = 0; i < n; i++) J[i * n + j] = tmp[i];
  }
  /* x = -J J^T g */
  for (int i = 0; i < n; i++) {
    double s = 0.0;
    for (int m = 0; m < n; m++) s += J[m * n + i] * g[m];
    tmp[i] = s;
  }
  for (int m = 0; m < n; m++) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += J[m * n + i] * tmp[i];
    x[m] = -s;
  }
  for (int e = 0; e < ne; e++) eq_done[e] = 0;
  int q = 0, budget = 3 * (n + ne + 2 * ni) + 10;
  for (;;) {
    /* the constraint to add: an equality not yet active, else the most violated side */
    int k = -1;
    double worst = 0.0;
    for (int e = 0; e < ne && k < 0; e++) {
      if (eq_done[e]) continue;
      double s = dot(n, A + e * n, x) - b[e];
      k = 2 * ni + 2 * e + (s > 0.0 ? 1 : 0);
    }
    if (k < 0) {
      for (int row = 0; row < ni; row++) {
        double c = dot(n, C + row * n, x);
        double sl = c - lo[row], su = hi[row] - c;
        if (sl < -1e-12 * (1.0 + fabs(lo[row])) && sl < worst) {
          worst = sl;
          k = 2 * row;
        }
        if (su < -1e-12 * (1.0 + fabs(hi[row])) && su < worst) {
          worst = su;
          k = 2 * row + 1;
        }
      }
      if (k < 0) break; /* every row holds: the optimum */
    }
    double up = 0.0; /* the new constraint's multiplier */
    for (;;) {
      if (--budget < 0) return -2;
      double bp = gi_normal(&p, k, nv);
      double slack = dot(n, nv, x) - bp;
      for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int m = 0; m < n; m++) s += J[m * n + i] * nv[m];
        d[i] = s; /* d = J^T n_p */
      }
      for (int m = 0; m < n; m++) {
        double s = 0.0;
        for (int i = q; i < n; i++) s += J[m * n + i] * d[i];
        z[m] = s; /* the primal step direction J2 J2^T n_p */
      }
      for (int i = q - 1; i >= 0; i--) { /* r = R^-1 d1: the active multipliers' rates */
        double s = d[i];
        for (int j = i + 1; j < q; j++) s -= R[i * n + j] * r[j];
        r[i] = s / R[i * n + i];
      }
      double t1 = INFINITY, t2 = INFINITY;
      int drop = -1;
      for (int i = 0; i < q; i++) {
        if (active[i] >= 2 * ni || !(r[i] > 0.0)) continue; /* equalities are never dropped */
        double ratio = u[i] / r[i];
        if (ratio < t1) {
          t1 = ratio;
          drop = i;
        }
      }
      double zn = dot(n, z, nv);
      double scale = dot(n, nv, nv);
      if (zn > 1e-14 * scale) t2 = -slack / zn;
      if (t2 < 0.0) t2 = 0.0; /* an equality met to rounding already */
      if (isinf(t1) && isinf(t2)) {
        /* an equality dependent on the active ones and already met (to 1e-9 (1 + |b|)): redundant */
        if (k >= 2 * ni && fabs(slack) <= 1e-9 * (1.0 + fabs(bp))) {
          eq_done[(k - 2 * ni) / 2] = 1;
          break;
        }
        return -2; /* infeasible, or dependent on the active normals */
      }
      double t = t2 < t1 ? t2 : t1;
      if (!isinf(t2)) {
        for (int m = 0; m < n; m++) x[m] += t * z[m];
      }
      for (int i = 0; i < q; i++) u[i] -= t * r[i];
      up += t;
      if (t2 <= t1) { /* a full step: the constraint becomes active */
        for (int i = n - 1; i > q; i--) {
          double a = d[i - 1], c2 = d[i];
          if (c2 == 0.0) continue;
          double h = hypot(a, c2), c = a / h, s = c2 / h;
          d[i - 1] = h;
          d[i] = 0.0;
          for (int m = 0; m < n; m++) {
            double ja = J[m * n + i - 1], jb = J[m * n + i];
            J[m * n + i - 1] = c * ja + s * jb;
            J[m * n + i] = -s * ja + c * jb;
          }
        }
        for (int i = 0; i <= q; i++) R[i * n + q] = d[i];
        if (!(fabs(d[q]) > 1e-14 * sqrt(scale))) return -2;
        u[q] = up;
        active[q] = k;
        if (k >= 2 * ni) eq_done[(k - 2 * ni) / 2] = 1;
        q++;
        break;
      }
      /* a partial step: drop the active constraint whose multiplier reached zero */
      for (int j = drop; j < q - 1; j++) {
        active[j] = active[j + 1];
        u[j] = u[j + 1];
        for (int i = 0; i < n; i++) R[i * n + j] = R[i * n + j + 1];
      }
      q--;
      for (int j = drop; j < q; j++) { /* R is upper Hessenberg from column drop: rotate rows j, j+1 */
        double a = R[j * n + j], c2 = R[(j + 1) * n + j];
        double h = hypot(a, c2), c = a / h, s = c2 / h;
        for (int m = j; m < q; m++) {
          double ra = R[j * n + m], rb = R[(j + 1) * n + m];
          R[j * n + m] = c * ra + s * rb;
          R[(j + 1) * n + m] = -s * ra + c * rb;
        }
        for (int m = 0; m < n; m++) {
          double ja = J[m * n + j], jb = J[m * n + j + 1];
          J[m * n + j] = c * ja + s * jb;
          J[m * n + j + 1] = -s * ja + c * jb;
        }
      }
      for (int i = 0; i < n; i++) R[i * n + q] = 0.0;
    }
  }
  for (int i = 0; i < n; i++)
    if (!isfinite(x[i])) return -2;
  return 2;
}

/* One problem bound by address (fo_new), solved per call with one argument (fo_call): fo_solve,
 * and when a row is violated there and gi_work is given, gi_solve; then on success (1 or 2)
 * x = T z + t, or x = D z when T is NULL (wbc/compiled_qp.py CompiledAssembly.expand, the solver's
 * variables to x = [a, f, u] in SI units). */
typedef struct {
  int n, ne, ni, nx;
  const double *H, *g, *A, *b, *C, *lo, *hi, *T, *t, *D;
  double *work, *z, *x, *gi_work;
} fo_ctx;

void *fo_new(const int *sizes, const double **arrays, double *work, double *z, double *x, double *gi_work) {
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
  c->gi_work = gi_work;
  return c;
}

void fo_free(void *ctx) { free(ctx); }

int fo_call(void *ctx) {
  fo_ctx *c = (fo_ctx *)ctx;
  int ok = fo_solve(c->n, c->ne, c->ni, c->H, c->g, c->A, c->b, c->C, c->lo, c->hi, c->work, c->z);
  if ((ok == 0 || ok == -3) && c->gi_work)
    ok = gi_solve(c->n, c->ne, c->ni, c->H, c->g, c->A, c->b, c->C, c->lo, c->hi, c->gi_work, c->z);
  if (ok != 1 && ok != 2) return ok;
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
  return ok;
}
