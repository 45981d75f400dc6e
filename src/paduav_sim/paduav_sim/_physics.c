/*
 * Compiled physics kernel of the PADUAV plant: the same arithmetic as
 * paduav_sim/dynamics.py (PaduavDynamics.accel) and paduav_sim/integrator.py (rkmk4_step),
 * in the same order, so that with IEEE double arithmetic (no -ffast-math, no FMA
 * contraction: setup.py passes -ffp-contract=off) a step gives the same bits as the Python
 * reference.  test_physics_kernel.py checks that bit for bit on random states.
 *
 * Python API (module paduav_sim._physics), every array a C-contiguous buffer of float64
 * (array.array('d') or a NumPy array):
 *
 *   accel(consts, R, beta, zeta, u, dist, flags) -> list of 8 floats
 *   advance(consts, state, act, cmd, dist, flags, alpha, h, n) -> None
 *
 *   consts (40,) : see paduav_sim.dynamics.PaduavDynamics.kernel_constants (with the hinge
 *                  model: end stop and friction, hinge_torque below)
 *   state (22,)  : p (3) [m, world], R (9, row-major body-to-world), beta (2) [rad],
 *                  zeta (8) = (v_b, omega_b, beta_dot) [m/s, rad/s, body]; updated in place
 *   act (8,)     : actuator outputs T1, T2 [N], tau1 (3), tau2 (3) [N m, subplane frames];
 *                  updated in place by the first-order lag act += alpha (cmd - act)
 *                  (alpha == 1: act = cmd) before each step
 *   cmd (8,)     : held commands, same layout
 *   u (8,)       : inputs of accel, same layout as act
 *   dist (6,)    : disturbance force (3) [N, world] and torque (3) [N m, body]
 *   flags        : bit 0: the force is present, bit 1: the torque is present
 *   alpha, h, n  : lag factor, step [s], number of steps
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

enum {
    C_ML, C_SX, C_SY, C_SZ, C_G, C_JBX, C_JBY, C_JBZ,
    C_PC1X, C_PC1Y, C_PC1Z, C_PC2X, C_PC2Y, C_PC2Z, C_M1, C_M2,
    C_JS1A, C_JS1B, C_JS1C, C_JS2A, C_JS2B, C_JS2C,
    C_MXX, C_MYY, C_MZZ, C_MXY, C_MXZ, C_MYZ, C_JYY1, C_JYY2,
    C_HON, C_HRANGE, C_HLO, C_HHI, C_HK, C_HC, C_HFRIC, C_HV, C_HF, C_HS, C_N
};

/* Hinge torque on subplane i about body +y: end stop and friction (dynamics.py hinge_torque). */
static double hinge_torque(const double *k, double beta, double bd)
{
    double tau = 0.0;
    if (k[C_HRANGE] != 0.0) {
        if (beta > k[C_HHI]) {
            tau = -(k[C_HK] * (beta - k[C_HHI]) + k[C_HC] * bd);
            if (tau > 0.0)
                tau = 0.0;
        } else if (beta < k[C_HLO]) {
            tau = k[C_HK] * (k[C_HLO] - beta) - k[C_HC] * bd;
            if (tau < 0.0)
                tau = 0.0;
        }
    }
    if (k[C_HFRIC] != 0.0)
        tau = tau - (k[C_HV] * bd + k[C_HF] * tanh(bd / k[C_HS]));
    return tau;
}

/* One subplane's contribution, written as in dynamics.py's accel. */
static void subplane(const double *k, int i, double beta, double bd, double thrust,
                     const double *tau, double vx, double vy, double vz, double wx, double wy,
                     double wz, double *fv, double *fw, double *fb, double *mw)
{
    double c = cos(beta);
    double sn = sin(beta);
    double px = k[C_PC1X + 3 * i], py = k[C_PC1Y + 3 * i], pz = k[C_PC1Z + 3 * i];
    double mk = k[C_M1 + i];
    double ja = k[C_JS1A + 3 * i], jb_ = k[C_JS1B + 3 * i], jc = k[C_JS1C + 3 * i];
    double vkx = vx + (wy * pz - wz * py);
    double vky = vy + (wz * px - wx * pz);
    double vkz = vz + (wx * py - wy * px);
    double ax = mk * (wy * vkz - wz * vky);
    double ay = mk * (wz * vkx - wx * vkz);
    double az = mk * (wx * vky - wy * vkx);
    fw[0] -= py * az - pz * ay;
    fw[1] -= pz * ax - px * az;
    fw[2] -= px * ay - py * ax;
    double ux = c * wx - sn * wz;
    double uz = sn * wx + c * wz;
    double lam = wy + bd;
    double hx = -ja * uz * bd + (jc - jb_) * lam * uz;
    double hy = (ja - jc) * ux * uz;
    double hz = jc * ux * bd + (jb_ - ja) * ux * lam;
    double fx = thrust * sn;
    double fz = thrust * c;
    fv[0] += fx;
    fv[2] += fz;
    double dx = tau[0] - hx;
    double dy = tau[1] - hy;
    double dz = tau[2] - hz;
    fw[0] += py * fz + c * dx + sn * dz;
    fw[1] += pz * fx - px * fz + dy;
    fw[2] += -py * fx - sn * dx + c * dz;
    *fb = dy;
    mw[0] += ja * c * c + jc * sn * sn;
    mw[1] += ja * sn * sn + jc * c * c;
    mw[2] += (jc - ja) * sn * c;
}

/* zeta_dot (8) of eq. 44; u = (T1, T2, tau1 (3), tau2 (3)). */
static void accel(const double *k, const double *R, const double *beta, const double *zeta,
                  const double *u, const double *dist, int flags, double *out)
{
    double vx = zeta[0], vy = zeta[1], vz = zeta[2];
    double wx = zeta[3], wy = zeta[4], wz = zeta[5];
    double mL = k[C_ML];
    double sx = k[C_SX], sy = k[C_SY], sz = k[C_SZ];
    double g = k[C_G];
    double gbx = -g * R[6], gby = -g * R[7], gbz = -g * R[8];
    double wxs0 = wy * sz - wz * sy, wxs1 = wz * sx - wx * sz, wxs2 = wx * sy - wy * sx;
    double fv[3], fw[3], mw[3] = {0.0, 0.0, 0.0}, fb1, fb2;
    fv[0] = mL * gbx - (mL * (wy * vz - wz * vy) + (wy * wxs2 - wz * wxs1));
    fv[1] = mL * gby - (mL * (wz * vx - wx * vz) + (wz * wxs0 - wx * wxs2));
    fv[2] = mL * gbz - (mL * (wx * vy - wy * vx) + (wx * wxs1 - wy * wxs0));
    double jbx = k[C_JBX], jby = k[C_JBY], jbz = k[C_JBZ];
    fw[0] = (sy * gbz - sz * gby) - (wy * jbz * wz - wz * jby * wy);
    fw[1] = (sz * gbx - sx * gbz) - (wz * jbx * wx - wx * jbz * wz);
    fw[2] = (sx * gby - sy * gbx) - (wx * jby * wy - wy * jbx * wx);
    subplane(k, 0, beta[0], zeta[6], u[0], u + 2, vx, vy, vz, wx, wy, wz, fv, fw, &fb1, mw);
    subplane(k, 1, beta[1], zeta[7], u[1], u + 5, vx, vy, vz, wx, wy, wz, fv, fw, &fb2, mw);
    if (k[C_HON] != 0.0) {
        fb1 = fb1 + hinge_torque(k, beta[0], zeta[6]);
        fb2 = fb2 + hinge_torque(k, beta[1], zeta[7]);
    }
    if (flags & 1) {
        const double *fd = dist;
        fv[0] += R[0] * fd[0] + R[3] * fd[1] + R[6] * fd[2];
        fv[1] += R[1] * fd[0] + R[4] * fd[1] + R[7] * fd[2];
        fv[2] += R[2] * fd[0] + R[5] * fd[1] + R[8] * fd[2];
    }
    if (flags & 2) {
        fw[0] += dist[3];
        fw[1] += dist[4];
        fw[2] += dist[5];
    }
    double ss = sx * sx + sy * sy + sz * sz;
    double a11 = k[C_MXX] + mw[0] - (ss - sx * sx) / mL;
    double a22 = k[C_MYY] - (ss - sy * sy) / mL;
    double a33 = k[C_MZZ] + mw[1] - (ss - sz * sz) / mL;
    double a12 = k[C_MXY] + sx * sy / mL;
    double a13 = k[C_MXZ] + mw[2] + sx * sz / mL;
    double a23 = k[C_MYZ] + sy * sz / mL;
    double b1 = fw[0] - (sy * fv[2] - sz * fv[1]) / mL;
    double b2 = fw[1] - fb1 - fb2 - (sz * fv[0] - sx * fv[2]) / mL;
    double b3 = fw[2] - (sx * fv[1] - sy * fv[0]) / mL;
    double c11 = a22 * a33 - a23 * a23;
    double c12 = a13 * a23 - a12 * a33;
    double c13 = a12 * a23 - a13 * a22;
    double c22 = a11 * a33 - a13 * a13;
    double c23 = a12 * a13 - a11 * a23;
    double c33 = a11 * a22 - a12 * a12;
    double det = a11 * c11 + a12 * c12 + a13 * c13;
    double alx = (c11 * b1 + c12 * b2 + c13 * b3) / det;
    double aly = (c12 * b1 + c22 * b2 + c23 * b3) / det;
    double alz = (c13 * b1 + c23 * b2 + c33 * b3) / det;
    out[0] = (fv[0] + (sy * alz - sz * aly)) / mL;
    out[1] = (fv[1] + (sz * alx - sx * alz)) / mL;
    out[2] = (fv[2] + (sx * aly - sy * alx)) / mL;
    out[3] = alx;
    out[4] = aly;
    out[5] = alz;
    out[6] = fb1 / k[C_JYY1] - aly;
    out[7] = fb2 / k[C_JYY2] - aly;
}

/* out = R exp(hat(t)) (integrator.py mul_exp). */
static void mul_exp(const double *r, double tx, double ty, double tz, double *out)
{
    double t2 = tx * tx + ty * ty + tz * tz;
    double a, b;
    if (t2 < 1e-12) {
        a = 1.0 - t2 / 6.0;
        b = 0.5 - t2 / 24.0;
    } else {
        double t = sqrt(t2);
        a = sin(t) / t;
        b = (1.0 - cos(t)) / t2;
    }
    double e0 = 1.0 - b * (ty * ty + tz * tz);
    double e1 = -a * tz + b * tx * ty;
    double e2 = a * ty + b * tx * tz;
    double e3 = a * tz + b * tx * ty;
    double e4 = 1.0 - b * (tx * tx + tz * tz);
    double e5 = -a * tx + b * ty * tz;
    double e6 = -a * ty + b * tx * tz;
    double e7 = a * tx + b * ty * tz;
    double e8 = 1.0 - b * (tx * tx + ty * ty);
    out[0] = r[0] * e0 + r[1] * e3 + r[2] * e6;
    out[1] = r[0] * e1 + r[1] * e4 + r[2] * e7;
    out[2] = r[0] * e2 + r[1] * e5 + r[2] * e8;
    out[3] = r[3] * e0 + r[4] * e3 + r[5] * e6;
    out[4] = r[3] * e1 + r[4] * e4 + r[5] * e7;
    out[5] = r[3] * e2 + r[4] * e5 + r[5] * e8;
    out[6] = r[6] * e0 + r[7] * e3 + r[8] * e6;
    out[7] = r[6] * e1 + r[7] * e4 + r[8] * e7;
    out[8] = r[6] * e2 + r[7] * e5 + r[8] * e8;
}

/* integrator.py _dexpinv */
static void dexpinv(double tx, double ty, double tz, double wx, double wy, double wz,
                    double *out)
{
    double cx = ty * wz - tz * wy;
    double cy = tz * wx - tx * wz;
    double cz = tx * wy - ty * wx;
    double ccx = ty * cz - tz * cy;
    double ccy = tz * cx - tx * cz;
    double ccz = tx * cy - ty * cx;
    out[0] = wx + 0.5 * cx + ccx / 12.0;
    out[1] = wy + 0.5 * cy + ccy / 12.0;
    out[2] = wz + 0.5 * cz + ccz / 12.0;
}

static void rv(const double *r, double vx, double vy, double vz, double *out)
{
    out[0] = r[0] * vx + r[1] * vy + r[2] * vz;
    out[1] = r[3] * vx + r[4] * vy + r[5] * vz;
    out[2] = r[6] * vx + r[7] * vy + r[8] * vz;
}

/* One RKMK4 step of integrator.py rkmk4_step; x = state (22), updated in place. */
static void rkmk4_step(const double *k, double *x, const double *u, const double *dist,
                       int flags, double h)
{
    double *p = x, *R = x + 3, *beta = x + 12, *z = x + 14;
    double hh = 0.5 * h;
    double a1[8], a2[8], a3[8], a4[8], z2[8], z3[8], z4[8];
    double R2[9], R3[9], R4[9], b[2], th2[3], th3[3], th4[3];
    double q1[3], q2[3], q3[3], q4[3];
    int i;
    accel(k, R, beta, z, u, dist, flags, a1);
    double t2x = hh * z[3], t2y = hh * z[4], t2z = hh * z[5];
    mul_exp(R, t2x, t2y, t2z, R2);
    for (i = 0; i < 8; i++)
        z2[i] = z[i] + hh * a1[i];
    b[0] = beta[0] + hh * z[6];
    b[1] = beta[1] + hh * z[7];
    accel(k, R2, b, z2, u, dist, flags, a2);
    dexpinv(t2x, t2y, t2z, z2[3], z2[4], z2[5], th2);
    double t3x = hh * th2[0], t3y = hh * th2[1], t3z = hh * th2[2];
    mul_exp(R, t3x, t3y, t3z, R3);
    for (i = 0; i < 8; i++)
        z3[i] = z[i] + hh * a2[i];
    b[0] = beta[0] + hh * z2[6];
    b[1] = beta[1] + hh * z2[7];
    accel(k, R3, b, z3, u, dist, flags, a3);
    dexpinv(t3x, t3y, t3z, z3[3], z3[4], z3[5], th3);
    double t4x = h * th3[0], t4y = h * th3[1], t4z = h * th3[2];
    mul_exp(R, t4x, t4y, t4z, R4);
    for (i = 0; i < 8; i++)
        z4[i] = z[i] + h * a3[i];
    b[0] = beta[0] + h * z3[6];
    b[1] = beta[1] + h * z3[7];
    accel(k, R4, b, z4, u, dist, flags, a4);
    dexpinv(t4x, t4y, t4z, z4[3], z4[4], z4[5], th4);
    double h6 = h / 6.0;
    rv(R, z[0], z[1], z[2], q1);
    rv(R2, z2[0], z2[1], z2[2], q2);
    rv(R3, z3[0], z3[1], z3[2], q3);
    rv(R4, z4[0], z4[1], z4[2], q4);
    for (i = 0; i < 3; i++)
        p[i] = p[i] + h6 * ((((0.0 + q1[i]) + 2.0 * q2[i]) + 2.0 * q3[i]) + q4[i]);
    double Rn[9];
    mul_exp(R, h6 * (z[3] + 2.0 * th2[0] + 2.0 * th3[0] + th4[0]),
            h6 * (z[4] + 2.0 * th2[1] + 2.0 * th3[1] + th4[1]),
            h6 * (z[5] + 2.0 * th2[2] + 2.0 * th3[2] + th4[2]), Rn);
    for (i = 0; i < 9; i++)
        R[i] = Rn[i];
    beta[0] = beta[0] + h6 * (z[6] + 2.0 * z2[6] + 2.0 * z3[6] + z4[6]);
    beta[1] = beta[1] + h6 * (z[7] + 2.0 * z2[7] + 2.0 * z3[7] + z4[7]);
    for (i = 0; i < 8; i++)
        z[i] = z[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
}

/* Get a float64 buffer of exactly n items (writable if asked); 0 on success. */
static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t n, int writable,
                      const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0 ||
        view->len != n * 8) {
        PyErr_Format(PyExc_ValueError, "%s: expected a contiguous float64 buffer of %zd items",
                     name, n);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *py_accel(PyObject *self, PyObject *args)
{
    PyObject *o[6];
    int flags;
    static const Py_ssize_t sizes[6] = {C_N, 9, 2, 8, 8, 6};
    static const char *names[6] = {"consts", "R", "beta", "zeta", "u", "dist"};
    Py_buffer v[6];
    int i, got = 0;
    double out[8];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOi:accel", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &flags))
        return NULL;
    for (i = 0; i < 6; i++, got++)
        if (get_buffer(o[i], &v[i], sizes[i], 0, names[i]) < 0)
            break;
    if (got == 6)
        accel((const double *)v[0].buf, (const double *)v[1].buf, (const double *)v[2].buf,
              (const double *)v[3].buf, (const double *)v[4].buf, (const double *)v[5].buf,
              flags, out);
    for (i = 0; i < got; i++)
        PyBuffer_Release(&v[i]);
    if (got != 6)
        return NULL;
    PyObject *res = PyList_New(8);
    if (res == NULL)
        return NULL;
    for (i = 0; i < 8; i++) {
        PyObject *f = PyFloat_FromDouble(out[i]);
        if (f == NULL) {
            Py_DECREF(res);
            return NULL;
        }
        PyList_SET_ITEM(res, i, f);
    }
    return res;
}

static PyObject *py_advance(PyObject *self, PyObject *args)
{
    PyObject *o[5];
    int flags;
    double alpha, h;
    Py_ssize_t n, s;
    static const Py_ssize_t sizes[5] = {C_N, 22, 8, 8, 6};
    static const int writable[5] = {0, 1, 1, 0, 0};
    static const char *names[5] = {"consts", "state", "act", "cmd", "dist"};
    Py_buffer v[5];
    int i, got = 0;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOiddn:advance", &o[0], &o[1], &o[2], &o[3], &o[4],
                          &flags, &alpha, &h, &n))
        return NULL;
    for (i = 0; i < 5; i++, got++)
        if (get_buffer(o[i], &v[i], sizes[i], writable[i], names[i]) < 0)
            break;
    if (got == 5) {
        const double *k = (const double *)v[0].buf;
        double *x = (double *)v[1].buf;
        double *act = (double *)v[2].buf;
        const double *cmd = (const double *)v[3].buf;
        const double *dist = (const double *)v[4].buf;
        for (s = 0; s < n; s++) {
            if (alpha == 1.0) {
                for (i = 0; i < 8; i++)
                    act[i] = cmd[i];
            } else {
                for (i = 0; i < 8; i++)
                    act[i] = act[i] + alpha * (cmd[i] - act[i]);
            }
            rkmk4_step(k, x, act, dist, flags, h);
        }
    }
    for (i = 0; i < got; i++)
        PyBuffer_Release(&v[i]);
    if (got != 5)
        return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"accel", py_accel, METH_VARARGS,
     "accel(consts, R, beta, zeta, u, dist, flags) -> zeta_dot (list of 8 floats)"},
    {"advance", py_advance, METH_VARARGS,
     "advance(consts, state, act, cmd, dist, flags, alpha, h, n): n RKMK4 steps in place"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_physics",
    "Compiled RKMK4 step and eq. 44 dynamics of the PADUAV plant (see _physics.c).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__physics(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddIntConstant(m, "N_CONSTANTS", C_N) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
