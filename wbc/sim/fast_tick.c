/* The closed-loop harness's own per-tick work in C: wbc/sim/harness.py's readable loop, statement
 * for statement (wbc/sim/fast_tick.py loads it; tests/test_fast_tick.py checks it bit for bit).
 *
 * Per 1 ms tick the Python loop makes one call, ft_advance, or, when something runs between the clip
 * and MuJoCo's step (observers, pushes, the actuators' state logged), two and MuJoCo's step:
 *   ft_measure(ctx)   the state in the controller's convention (robots/conventions.py
 *                     StateMap.from_mujoco), the finite-state check, the feet's contact flags and
 *                     world forces (wbc/sim/contacts.py FootContacts.measure) and the fall check's
 *                     tilt and height (robots/roots.py tilt, position), into the context's arrays;
 *   ft_command(ctx, row)  the command clipped to the actuator envelope into MuJoCo's ctrl
 *                     (wbc/sim/plant.py Plant.clip) and, for row >= 0, the harness's log row
 *                     (t, q, v, u_cmd, u, contact, foot_forces: harness.py TickLogger);
 *   ft_advance(ctx, row, tick)  ft_command, MuJoCo's mj_step (substeps times), the bad-acceleration check
 *                     and, unless the tick's own measurement found a fall, the next tick's ft_measure.
 * mju_error inside the step (MuJoCo's default handler would end the process) is caught and its
 * message returned (ft_error), as the Python binding's mj_step raises it.
 * Compiled with -ffp-contract=off -fno-fast-math: the floating-point operations are Python's and
 * numpy's, in their order. mj_contactForce and mj_step are MuJoCo's own functions (their addresses are passed in).
 */
#include <math.h>
#include <setjmp.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

typedef void (*contact_force_fn)(const mjModel *, const mjData *, int, mjtNum *);
typedef void (*step_fn)(const mjModel *, mjData *);
typedef void (*error_fn)(const char *);

/* return bits of ft_measure */
#define FT_NONFINITE 1
#define FT_FALLEN 2
/* return bits of ft_command */
#define FT_SATURATED 1
#define FT_UNSET 2 /* the command's or the log's arrays are not set: nothing written */
/* further return bits of ft_advance; its next measurement's bits are shifted by FT_NEXT_SHIFT */
#define FT_BADQACC 4 /* MuJoCo reported bad accelerations: nothing measured */
#define FT_MJERROR 8 /* mju_error inside the step (ft_error has its message): nothing measured */
#define FT_NEXT_SHIFT 4

/* tilt kinds (wbc/sim/fast_tick.py TILT_*) */
#define TILT_PITCH_COORDINATE 0 /* pitch is one coordinate of q, no roll */
#define TILT_QUATERNION 1       /* Z-Y-X angles of the unit quaternion (x, y, z, w) at q[quat] */

typedef struct {
  const mjModel *m;
  mjData *d;
  contact_force_fn contact_force;
  int nq, nv, nu, nu_mj, nf, ngeom;
  int free;                  /* MuJoCo free joint: quaternion (w, x, y, z) and world linear velocity */
  const int *q_idx, *v_idx;  /* Pinocchio index i -> MuJoCo qpos / qvel index */
  const long *foot_of_geom;  /* foot index of each geom, -1 */
  const long *foot_geom;     /* geom of each foot */
  double threshold_n;
  /* the fall check */
  int tilt_kind, tilt_index, height_index, check_height;
  double fall_height_m, fall_tilt_rad;
  /* outputs of ft_measure */
  double *q, *v, *forces;
  unsigned char *contact;
  double pitch, roll;
  /* inputs of ft_command */
  const double *u_cmd, *lo, *hi;
  /* the log's channels (row-major, capacity rows) */
  double *log_t, *log_q, *log_v, *log_ucmd, *log_u, *log_forces;
  unsigned char *log_contact;
  /* ft_advance: MuJoCo's step, its error hook, the substeps, the last ft_measure's bits */
  step_fn step;
  error_fn *user_error;
  int substeps, measured;
  /* optional timing of ft_advance's step (CLOCK_MONOTONIC s, Python's perf_counter): a stamp just
   * before it and its duration, at the tick's index while it is below cap_timed */
  double *stamp_s, *physics_s;
  long cap_timed;
  char error[512];
} ft_ctx;

int ft_sizeof(void) { return (int)sizeof(ft_ctx); }

void *ft_new(const mjModel *m, mjData *d, void *contact_force, const int *sizes, const int *q_idx,
             const int *v_idx, const long *foot_of_geom, const long *foot_geom, const double *reals,
             double *q, double *v, double *forces, unsigned char *contact) {
  ft_ctx *c = (ft_ctx *)calloc(1, sizeof(ft_ctx));
  if (!c) return NULL;
  c->m = m;
  c->d = d;
  c->contact_force = (contact_force_fn)contact_force;
  c->nq = sizes[0];
  c->nv = sizes[1];
  c->nu = sizes[2];
  c->nu_mj = sizes[3];
  c->nf = sizes[4];
  c->ngeom = sizes[5];
  c->free = sizes[6];
  c->tilt_kind = sizes[7];
  c->tilt_index = sizes[8];
  c->height_index = sizes[9];
  c->check_height = sizes[10];
  c->q_idx = q_idx;
  c->v_idx = v_idx;
  c->foot_of_geom = foot_of_geom;
  c->foot_geom = foot_geom;
  c->threshold_n = reals[0];
  c->fall_height_m = reals[1];
  c->fall_tilt_rad = reals[2];
  c->q = q;
  c->v = v;
  c->forces = forces;
  c->contact = contact;
  return c;
}

void ft_free(void *ctx) { free(ctx); }

void ft_set_command(void *ctx, const double *u_cmd, const double *lo, const double *hi) {
  ft_ctx *c = (ft_ctx *)ctx;
  c->u_cmd = u_cmd;
  c->lo = lo;
  c->hi = hi;
}

void ft_set_log(void *ctx, double *t, double *q, double *v, double *ucmd, double *u, unsigned char *contact,
                double *forces) {
  ft_ctx *c = (ft_ctx *)ctx;
  c->log_t = t;
  c->log_q = q;
  c->log_v = v;
  c->log_ucmd = ucmd;
  c->log_u = u;
  c->log_contact = contact;
  c->log_forces = forces;
}

double ft_pitch(void *ctx) { return ((ft_ctx *)ctx)->pitch; }
double ft_roll(void *ctx) { return ((ft_ctx *)ctx)->roll; }

/* StateMap.from_mujoco */
static void read_state(ft_ctx *c) {
  const mjtNum *qpos = c->d->qpos, *qvel = c->d->qvel;
  double *q = c->q, *v = c->v;
  for (int i = 0; i < c->nq; i++) q[i] = qpos[c->q_idx[i]];
  for (int i = 0; i < c->nv; i++) v[i] = qvel[c->v_idx[i]];
  if (!c->free) return;
  double w = q[3], x = q[4], y = q[5], z = q[6];
  double n = 1.0 / sqrt(w * w + x * x + y * y + z * z);
  x = x * n;
  y = y * n;
  z = z * n;
  w = w * n;
  q[3] = x;
  q[4] = y;
  q[5] = z;
  q[6] = w;
  double vx = v[0], vy = v[1], vz = v[2];
  v[0] = ((1 - 2 * (y * y + z * z)) * vx + (2 * (x * y + z * w)) * vy) + (2 * (x * z - y * w)) * vz;
  v[1] = ((2 * (x * y - z * w)) * vx + (1 - 2 * (x * x + z * z)) * vy) + (2 * (y * z + x * w)) * vz;
  v[2] = ((2 * (x * z + y * w)) * vx + (2 * (y * z - x * w)) * vy) + (1 - 2 * (x * x + y * y)) * vz;
}

/* FootContacts.measure: the force on geom2 from geom1 turned into the world (f^T F, the frame's
 * rows are the normal and the tangents), on the foot with the sign of its side */
static void measure_contacts(ft_ctx *c) {
  const mjData *d = c->d;
  double *forces = c->forces;
  mjtNum f6[6];
  memset(forces, 0, sizeof(double) * 3 * (size_t)c->nf);
  for (int k = 0; k < d->ncon; k++) {
    const mjContact *con = d->contact + k;
    int g1 = con->geom[0], g2 = con->geom[1];
    /* a flex's contact has geom -1: no foot (the readable code has no flexes to meet) */
    long i = (g1 >= 0 && g1 < c->ngeom) ? c->foot_of_geom[g1] : -1;
    if (i < 0) {
      i = (g2 >= 0 && g2 < c->ngeom) ? c->foot_of_geom[g2] : -1;
      if (i < 0) continue;
    }
    c->contact_force(c->m, d, k, f6);
    const mjtNum *F = con->frame;
    double *fi = forces + 3 * i;
    int plus = g2 == c->foot_geom[i];
    for (int j = 0; j < 3; j++) {
      double w = (f6[0] * F[j] + f6[1] * F[3 + j]) + f6[2] * F[6 + j];
      if (plus)
        fi[j] += w;
      else
        fi[j] -= w;
    }
  }
  for (int i = 0; i < c->nf; i++) c->contact[i] = forces[3 * i + 2] > c->threshold_n;
}

/* Root.tilt and the harness's fall test (height of the trunk, pitch, roll) */
static int fallen(ft_ctx *c) {
  const double *q = c->q;
  double pitch, roll;
  if (c->tilt_kind == TILT_QUATERNION) {
    int a = c->tilt_index;
    double x = q[a], y = q[a + 1], z = q[a + 2], w = q[a + 3];
    double s = 2.0 * (w * y - z * x);
    s = s < 1.0 ? s : 1.0;   /* Python's min(1.0, s) */
    s = s > -1.0 ? s : -1.0; /* max(-1.0, s) */
    pitch = asin(s);
    roll = atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
  } else {
    pitch = q[c->tilt_index];
    roll = 0.0;
  }
  c->pitch = pitch;
  c->roll = roll;
  double ap = fabs(pitch), ar = fabs(roll);
  double tilt = ar > ap ? ar : ap; /* max(abs(pitch), abs(roll)) */
  if (c->check_height && q[c->height_index] < c->fall_height_m) return 1;
  return tilt > c->fall_tilt_rad;
}

static int measure(ft_ctx *c) {
  read_state(c);
  for (int i = 0; i < c->nq; i++)
    if (!isfinite(c->q[i])) return FT_NONFINITE;
  for (int i = 0; i < c->nv; i++)
    if (!isfinite(c->v[i])) return FT_NONFINITE;
  measure_contacts(c);
  return fallen(c) ? FT_FALLEN : 0;
}

int ft_measure(void *ctx) {
  ft_ctx *c = (ft_ctx *)ctx;
  return c->measured = measure(c);
}

/* numpy's maximum and minimum: a NaN on either side propagates */
static inline double np_maximum(double a, double b) { return (a >= b || isnan(a)) ? a : b; }
static inline double np_minimum(double a, double b) { return (a <= b || isnan(a)) ? a : b; }

int ft_command(void *ctx, long row) {
  ft_ctx *c = (ft_ctx *)ctx;
  const double *u = c->u_cmd;
  mjtNum *ctrl = c->d->ctrl;
  int saturated = 0;
  if (!u || !c->lo || !c->hi) return FT_UNSET; /* ft_set_command not called: nothing written */
  if (row >= 0 && !c->log_t) return FT_UNSET;  /* ft_set_log not called */
  for (int i = 0; i < c->nu; i++) {
    double o = np_minimum(np_maximum(u[i], c->lo[i]), c->hi[i]);
    ctrl[i] = o;
    saturated |= o != u[i];
  }
  if (row >= 0) {
    size_t n = (size_t)row;
    c->log_t[n] = c->d->time;
    memcpy(c->log_q + n * c->nq, c->q, sizeof(double) * (size_t)c->nq);
    memcpy(c->log_v + n * c->nv, c->v, sizeof(double) * (size_t)c->nv);
    memcpy(c->log_ucmd + n * c->nu, u, sizeof(double) * (size_t)c->nu);
    memcpy(c->log_u + n * c->nu_mj, c->d->actuator_force, sizeof(double) * (size_t)c->nu_mj);
    memcpy(c->log_contact + n * c->nf, c->contact, (size_t)c->nf);
    memcpy(c->log_forces + n * 3 * c->nf, c->forces, sizeof(double) * 3 * (size_t)c->nf);
  }
  return saturated ? FT_SATURATED : 0;
}

void ft_set_step(void *ctx, void *step, void *user_error, int substeps) {
  ft_ctx *c = (ft_ctx *)ctx;
  c->step = (step_fn)step;
  c->user_error = (error_fn *)user_error;
  c->substeps = substeps;
}

void ft_set_timing(void *ctx, double *stamp_s, double *physics_s, long capacity) {
  ft_ctx *c = (ft_ctx *)ctx;
  c->stamp_s = stamp_s;
  c->physics_s = physics_s;
  c->cap_timed = capacity;
}

const char *ft_error(void *ctx) { return ((ft_ctx *)ctx)->error; }

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* mju_error's message, then back into step_physics (the handler must not return into MuJoCo); per
 * thread, as MuJoCo's own handler is */
static __thread jmp_buf step_jump;
static __thread char *step_error;
static void on_error(const char *msg) {
  strncpy(step_error, msg, 511);
  step_error[511] = 0;
  longjmp(step_jump, 1);
}

/* mujoco.mj_step(m, d, nstep=substeps); 1 after an mju_error */
static int step_physics(ft_ctx *c, long tick) {
  error_fn held = *c->user_error;
  volatile long timed = c->stamp_s && tick >= 0 && tick < c->cap_timed ? tick : -1;
  volatile double t0 = 0.0;
  step_error = c->error;
  *c->user_error = on_error;
  if (setjmp(step_jump)) {
    *c->user_error = held;
    return 1;
  }
  if (timed >= 0) t0 = c->stamp_s[timed] = now_s();
  for (int i = 0; i < c->substeps; i++) c->step(c->m, c->d);
  if (timed >= 0) {
    c->physics_s[timed] = now_s() - t0;
  }
  *c->user_error = held;
  return 0;
}

int ft_advance(void *ctx, long row, long tick) {
  ft_ctx *c = (ft_ctx *)ctx;
  if (!c->step) return FT_UNSET;
  int out = ft_command(ctx, row);
  if (out & FT_UNSET) return out;
  if (step_physics(c, tick)) return out | FT_MJERROR;
  if (c->d->warning[mjWARN_BADQACC].number) return out | FT_BADQACC;
  if (c->measured & FT_FALLEN) return out; /* the run ends: q, v, ... keep the fallen tick's state */
  c->measured = measure(c);
  return out | (c->measured << FT_NEXT_SHIFT);
}
