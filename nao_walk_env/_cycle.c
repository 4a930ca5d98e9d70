/* The controller's per-cycle arithmetic, compiled: the same IEEE operations in
 * the same order as the Python it replaces, so the same bits.
 *
 *   targets(...)  ==  CPGController.target_list for the paper's cosine stance
 *                     profile without the torso feedbacks (trajectory.foot_target,
 *                     joints.leg_angles, ik.leg_ik, the joint-limit clip)
 *   pd(...)       ==  pd.pd_velocity_list
 *   cpg_step(...) ==  PhaseOscillators.step without touches (eq. 1's Euler step)
 *   observation(...) == NaoWalkResidualEnv._observation (as float32 bytes)
 *   joint_split(...), contact_forces(...) == NaoSim.joint_lists' and .contacts' loops
 *   after_physics(...) == Trial.cycle after the physics substeps (axes, checks,
 *                     accelerometer, reward increments)
 *   residual_action(...) == NaoWalkResidualEnv.step's action check, clip and scaling
 *
 * Optional: nao_walk_env.controller falls back to the Python when this module
 * is not built (NAO_WALK_PURE_PYTHON=1 forces that), and
 * tests/test_cycle_kernel.py compares the two bit for bit. Why it exists:
 * BENCHMARKS.md, "Residual env against raw physics".
 *
 * Bit-identity notes. sin, cos, atan2, acos and fmod are the C library's, which
 * CPython's math module calls for finite arguments. math.hypot is CPython's own
 * algorithm, not the C library's hypot: it is called through the math module.
 * Build without floating-point contraction (-ffp-contract=off, setup.py): a
 * fused multiply-add rounds once where Python rounds twice.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* ik.py's constants, computed at import from the same expressions */
static double L1, L2, THIGH_OFFSET, REACH_MAX, REACH_MIN;
static double L1_SQ, L2_SQ, TWO_L1, L1_SQ_PLUS_L2_SQ, TWO_L1_L2, ANKLE_TO_SOLE;
static const double PI = 3.141592653589793;
static double TWO_PI; /* cpg.TWO_PI */
static PyObject *py_hypot; /* math.hypot */

/* math.hypot(x, y) of CPython; -1 and an exception on failure */
static int hypot_py(double x, double y, double *out)
{
    PyObject *a = PyFloat_FromDouble(x), *b = PyFloat_FromDouble(y), *r = NULL;
    if (a && b) {
        PyObject *args[2] = {a, b};
        r = PyObject_Vectorcall(py_hypot, args, 2, NULL);
    }
    Py_XDECREF(a);
    Py_XDECREF(b);
    if (!r)
        return -1;
    *out = PyFloat_AsDouble(r);
    Py_DECREF(r);
    return 0;
}

/* ik._sagittal_ik: hip pitch and knee putting the ankle at (x, z) */
static int sagittal_ik(double x, double z, double *hip_pitch, double *knee)
{
    double d;
    if (hypot_py(x, z, &d) < 0)
        return -1;
    if (d > REACH_MAX)
        d = REACH_MAX;
    else if (d < REACH_MIN)
        d = REACH_MIN;
    double psi = (x != 0.0 || z != 0.0) ? atan2(x, -z) : 0.0;
    double cos_knee = (L1_SQ_PLUS_L2_SQ - d * d) / TWO_L1_L2;
    double cos_hip = (L1_SQ + d * d - L2_SQ) / (TWO_L1 * d);
    if (!(-1.0 < cos_knee && cos_knee < 1.0))
        cos_knee = cos_knee < 1.0 ? -1.0 : 1.0;
    if (!(-1.0 < cos_hip && cos_hip < 1.0))
        cos_hip = cos_hip < 1.0 ? -1.0 : 1.0;
    double beta = acos(cos_knee);
    double a = acos(cos_hip);
    *hip_pitch = psi + a - THIGH_OFFSET;
    *knee = THIGH_OFFSET - (PI - beta);
    return 0;
}

/* joints.leg_angles (with ik.leg_ik at y = 0): one leg's 6 targets into out */
static int leg_angles(double x, double z, double sway, double lean, double *out)
{
    double za = z + ANKLE_TO_SOLE;
    double c = cos(lean), s = sin(lean);
    double xt = c * x - s * za, zt = s * x + c * za;
    /* leg_ik(xt, 0.0, zt, foot_pitch=lean) */
    double y = 0.0;
    double hip_roll = (y != 0.0 || zt != 0.0) ? atan2(y, -zt) : 0.0;
    double down, hip_pitch, knee;
    if (hypot_py(y, zt, &down) < 0)
        return -1;
    if (sagittal_ik(xt, -down, &hip_pitch, &knee) < 0)
        return -1;
    double ankle_pitch = lean - hip_pitch - knee;
    hip_roll -= sway;
    out[0] = 0.0;
    out[1] = hip_roll;
    out[2] = hip_pitch;
    out[3] = knee;
    out[4] = ankle_pitch;
    out[5] = -hip_roll;
    return 0;
}

/* trajectory.foot_target, eq. (3)-(6) */
static void foot_target(double phi, double alpha, double H, double h, double *x, double *z)
{
    phi = fmod(phi, 2.0 * PI);
    if (phi < 0.0)
        phi += 2.0 * PI;
    *x = 0.5 * alpha * cos(phi);
    if (phi < PI)
        *z = -H;
    else
        *z = -H - h * sin(phi);
}

/* a list or tuple of n floats, or their native doubles as bytes (cycle_kernel.packed: the
   constants, unboxed once), into buf; -1 and a TypeError otherwise */
static int floats(PyObject *seq, double *buf, Py_ssize_t n, const char *name)
{
    if (PyBytes_Check(seq) && PyBytes_GET_SIZE(seq) == n * (Py_ssize_t)sizeof(double)) {
        memcpy(buf, PyBytes_AS_STRING(seq), n * sizeof(double));
        return 0;
    }
    if (!(PyList_Check(seq) || PyTuple_Check(seq)) || PySequence_Fast_GET_SIZE(seq) != n) {
        PyErr_Format(PyExc_TypeError, "%s must be a list or tuple of %zd floats, or their bytes",
                     name, n);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (Py_ssize_t i = 0; i < n; i++) {
        buf[i] = PyFloat_Check(items[i]) ? PyFloat_AS_DOUBLE(items[i]) : PyFloat_AsDouble(items[i]);
        if (buf[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

static PyObject *list_of(const double *v, Py_ssize_t n)
{
    PyObject *out = PyList_New(n);
    if (!out)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (!f) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i, f);
    }
    return out;
}

#define N_UPPER 10
#define N_LEGS 12
#define N_RES 13

PyDoc_STRVAR(targets_doc,
"targets(phi, alpha, H, h, gamma, roll, residual, upper, leg_low, leg_high) -> list\n\n"
"CPGController.target_list (cosine stance, no torso feedback): the 22 joint\n"
"targets (rad). phi: [roll, left, right] phases; residual: None or 13 floats.");

static PyObject *targets(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "targets() takes 10 arguments");
        return NULL;
    }
    double phi[3], low[N_LEGS], high[N_LEGS], res[N_RES], legs[N_LEGS];
    double sc[5];
    if (floats(args[0], phi, 3, "phi") < 0)
        return NULL;
    for (int i = 0; i < 5; i++) {
        sc[i] = PyFloat_AsDouble(args[1 + i]);
        if (sc[i] == -1.0 && PyErr_Occurred())
            return NULL;
    }
    double alpha = sc[0], H = sc[1], h = sc[2], gamma = sc[3], roll = sc[4];
    PyObject *upper = args[7];
    if (!PyList_Check(upper) || PyList_GET_SIZE(upper) != N_UPPER) {
        PyErr_SetString(PyExc_TypeError, "upper must be a list of 10 floats");
        return NULL;
    }
    if (floats(args[8], low, N_LEGS, "leg_low") < 0 || floats(args[9], high, N_LEGS, "leg_high") < 0)
        return NULL;
    double sway, xl, zl, xr, zr;
    if (args[6] == Py_None) {
        sway = roll * sin(phi[0]);
        foot_target(phi[1], alpha, H, h, &xl, &zl);
        foot_target(phi[2], alpha, H, h, &xr, &zr);
        if (leg_angles(xl, zl, sway, gamma, legs) < 0 ||
            leg_angles(xr, zr, sway, gamma, legs + 6) < 0)
            return NULL;
    } else {
        if (floats(args[6], res, N_RES, "residual") < 0)
            return NULL;
        /* (_, d_alpha, d_h, d_gamma, d_roll, dxl, dzl, dxr, dzr, apl, arl, apr, arr) */
        sway = (roll + res[4]) * sin(phi[0]);
        double a = alpha + res[1];
        a = a > 0.0 ? a : 0.0; /* max(0.0, a): 0.0 unless a is larger (NaN too) */
        double hh = h + res[2];
        hh = hh > 0.0 ? hh : 0.0;
        double g = gamma + res[3];
        foot_target(phi[1], a, H, hh, &xl, &zl);
        foot_target(phi[2], a, H, hh, &xr, &zr);
        if (leg_angles(xl + res[5], zl + res[6], sway, g, legs) < 0 ||
            leg_angles(xr + res[7], zr + res[8], sway, g, legs + 6) < 0)
            return NULL;
        legs[4] += res[9];
        legs[5] += res[10];
        legs[10] += res[11];
        legs[11] += res[12];
    }
    PyObject *out = PyList_New(N_UPPER + N_LEGS);
    if (!out)
        return NULL;
    for (int i = 0; i < N_UPPER; i++) {
        PyObject *v = PyList_GET_ITEM(upper, i);
        Py_INCREF(v);
        PyList_SET_ITEM(out, i, v);
    }
    for (int i = 0; i < N_LEGS; i++) {
        double v = legs[i], lo = low[i], hi = high[i];
        v = v < lo ? lo : (v > hi ? hi : v);
        PyObject *f = PyFloat_FromDouble(v);
        if (!f) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, N_UPPER + i, f);
    }
    return out;
}

#define N_JOINTS 22

PyDoc_STRVAR(pd_doc,
"pd(q_target, q_target_prev, q, qd, p_gain, d_gain, dt, max_speed) -> list\n\n"
"pd.pd_velocity_list on 22 joints: the joint velocity commands (rad/s).");

static PyObject *pd(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "pd() takes 8 arguments");
        return NULL;
    }
    double t[N_JOINTS], t0[N_JOINTS], x[N_JOINTS], v[N_JOINTS], p[N_JOINTS], d[N_JOINTS];
    double u[N_JOINTS];
    int have_prev = args[1] != Py_None;
    if (floats(args[0], t, N_JOINTS, "q_target") < 0 ||
        (have_prev && floats(args[1], t0, N_JOINTS, "q_target_prev") < 0) ||
        floats(args[2], x, N_JOINTS, "q") < 0 || floats(args[3], v, N_JOINTS, "qd") < 0 ||
        floats(args[4], p, N_JOINTS, "p_gain") < 0 || floats(args[5], d, N_JOINTS, "d_gain") < 0)
        return NULL;
    double dt = PyFloat_AsDouble(args[6]);
    if (dt == -1.0 && PyErr_Occurred())
        return NULL;
    double hi = PyFloat_AsDouble(args[7]);
    if (hi == -1.0 && PyErr_Occurred())
        return NULL;
    double lo = -hi;
    for (int i = 0; i < N_JOINTS; i++) {
        double w = have_prev ? p[i] * (t[i] - x[i]) + d[i] * ((t[i] - t0[i]) / dt - v[i])
                             : p[i] * (t[i] - x[i]) + d[i] * (0.0 - v[i]);
        u[i] = w < lo ? lo : (w > hi ? hi : w);
    }
    return list_of(u, N_JOINTS);
}


#define N_VARYING 43
#define N_GAIT 17
/* p.getEulerFromQuaternion's pitch at +-90 degrees (its constant, not pi / 2) */
static const double PYBULLET_HALF_PI = 0.5 * 3.141592538;

PyDoc_STRVAR(observation_doc,
"observation(q, qd, fl, fr, orn, ang, axes, accel, alpha, phi, low, high, gait) -> bytearray\n\n"
"NaoWalkResidualEnv._observation: the 60 entries as float32 bytes (np.frombuffer).");

static PyObject *observation(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 13) {
        PyErr_SetString(PyExc_TypeError, "observation() takes 13 arguments");
        return NULL;
    }
    double q[N_JOINTS], qd[N_JOINTS], orn[4], ang[3], xa[3], za[3], acc[3], phi[3];
    double low[N_VARYING], high[N_VARYING], gait[N_GAIT], o[N_VARYING];
    PyObject *axes = args[6];
    if (!PyTuple_Check(axes) || PyTuple_GET_SIZE(axes) != 2) {
        PyErr_SetString(PyExc_TypeError, "axes must be a tuple (x axis, z axis)");
        return NULL;
    }
    double fl = PyFloat_AsDouble(args[2]), fr = PyFloat_AsDouble(args[3]);
    double alpha = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred())
        return NULL;
    if (floats(args[0], q, N_JOINTS, "q") < 0 || floats(args[1], qd, N_JOINTS, "qd") < 0 ||
        floats(args[4], orn, 4, "orn") < 0 || floats(args[5], ang, 3, "ang") < 0 ||
        floats(PyTuple_GET_ITEM(axes, 0), xa, 3, "x axis") < 0 ||
        floats(PyTuple_GET_ITEM(axes, 1), za, 3, "z axis") < 0 ||
        floats(args[7], acc, 3, "accel") < 0 || floats(args[9], phi, 3, "phi") < 0 ||
        floats(args[10], low, N_VARYING, "low") < 0 ||
        floats(args[11], high, N_VARYING, "high") < 0 ||
        floats(args[12], gait, N_GAIT, "gait") < 0)
        return NULL;
    double x = orn[0], y = orn[1], z = orn[2], w = orn[3];
    double wx = ang[0], wy = ang[1], wz = ang[2];
    /* roll, pitch: p.getEulerFromQuaternion's formula */
    double roll = atan2(2.0 * (y * z + w * x), w * w - x * x - y * y + z * z);
    double sarg = -2.0 * (x * z - w * y);
    double pitch;
    if (sarg <= -1.0)
        pitch = -PYBULLET_HALF_PI;
    else if (sarg >= 1.0)
        pitch = PYBULLET_HALF_PI;
    else
        pitch = asin(sarg);
    double yx = 2.0 * (x * y - w * z), yy = 1.0 - 2.0 * (x * x + z * z), yz = 2.0 * (y * z + w * x);
    int k = 0;
    for (int i = N_UPPER; i < N_JOINTS; i++)
        o[k++] = q[i];
    for (int i = N_UPPER; i < N_JOINTS; i++)
        o[k++] = qd[i];
    o[k++] = roll;
    o[k++] = pitch;
    o[k++] = wx * xa[0] + wy * xa[1] + wz * xa[2];
    o[k++] = wx * yx + wy * yy + wz * yz;
    o[k++] = wx * za[0] + wy * za[1] + wz * za[2];
    o[k++] = acc[0] * xa[0] + acc[1] * xa[1] + acc[2] * xa[2];
    o[k++] = acc[0] * yx + acc[1] * yy + acc[2] * yz;
    o[k++] = acc[0] * za[0] + acc[1] * za[1] + acc[2] * za[2];
    o[k++] = fl;
    o[k++] = fr;
    o[k++] = fl > 0.0 ? 1.0 : 0.0;
    o[k++] = fr > 0.0 ? 1.0 : 0.0;
    for (int i = 0; i < 3; i++) {
        o[k++] = sin(phi[i]);
        o[k++] = cos(phi[i]);
    }
    o[k++] = alpha;
    PyObject *out = PyByteArray_FromStringAndSize(NULL, (N_VARYING + N_GAIT) * sizeof(float));
    if (!out)
        return NULL;
    float *f = (float *)PyByteArray_AS_STRING(out);
    /* NaN (a physics blow-up) to 0, then clipped as min(max(v, lo), hi) picks:
       for entries inside their bounds (almost always) the value itself */
    for (int i = 0; i < N_VARYING; i++) {
        double v = o[i];
        if (v != v) {
            v = 0.0;
        } else {
            v = low[i] > v ? low[i] : v;
            v = high[i] < v ? high[i] : v;
        }
        f[i] = (float)v;
    }
    for (int i = 0; i < N_GAIT; i++)
        f[N_VARYING + i] = (float)gait[i];
    return out;
}

/* a 3x3 tuple of floats (cpg.py's k and delta) into m */
static int matrix3(PyObject *t, double m[3][3], const char *name)
{
    if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) != 3) {
        PyErr_Format(PyExc_TypeError, "%s must be a 3x3 tuple of floats", name);
        return -1;
    }
    for (int i = 0; i < 3; i++)
        if (floats(PyTuple_GET_ITEM(t, i), m[i], 3, name) < 0)
            return -1;
    return 0;
}

/* cpg.wrap: into [0, 2 pi) */
static double wrap(double phase)
{
    double p = fmod(phase, TWO_PI);
    if (p < 0.0)
        p += TWO_PI;
    return p >= TWO_PI ? 0.0 : p;
}

PyDoc_STRVAR(cpg_step_doc,
"cpg_step(phi, omega, k, delta, dt, omega_offset) -> list\n\n"
"PhaseOscillators.step without touches: the three phases after one Euler step of eq. (1).");

static PyObject *cpg_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "cpg_step() takes 6 arguments");
        return NULL;
    }
    double phi[3], k[3][3], d[3][3];
    if (floats(args[0], phi, 3, "phi") < 0 || matrix3(args[2], k, "k") < 0 ||
        matrix3(args[3], d, "delta") < 0)
        return NULL;
    double omega = PyFloat_AsDouble(args[1]), dt = PyFloat_AsDouble(args[4]);
    double off = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred())
        return NULL;
    double p1 = phi[0], p2 = phi[1], p3 = phi[2], w = omega + off;
    /* PhaseOscillators.derivative, term by term in its order */
    double d1 = w + k[0][1] * sin(p1 - p2 + d[0][1]) + k[0][2] * sin(p1 - p3 + d[0][2]);
    double d2 = w + k[1][0] * sin(p2 - p1 + d[1][0]) + k[1][2] * sin(p2 - p3 + d[1][2]);
    double d3 = w + k[2][0] * sin(p3 - p1 + d[2][0]) + k[2][1] * sin(p3 - p2 + d[2][1]);
    double out[3] = {wrap(p1 + dt * d1), wrap(p2 + dt * d2), wrap(p3 + dt * d3)};
    return list_of(out, 3);
}


PyDoc_STRVAR(joint_split_doc,
"joint_split(states) -> (q, qd)\n\n"
"NaoSim.joint_lists: p.getJointStates' tuples split into the angle and rate lists\n"
"(the same float objects).");

static PyObject *joint_split(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 1 || !PyTuple_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "joint_split() takes one tuple of joint states");
        return NULL;
    }
    PyObject *states = args[0];
    Py_ssize_t n = PyTuple_GET_SIZE(states);
    PyObject *q = PyList_New(n), *qd = PyList_New(n);
    if (!q || !qd)
        goto fail;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *s = PyTuple_GET_ITEM(states, i);
        if (!PyTuple_Check(s) || PyTuple_GET_SIZE(s) < 2) {
            PyErr_SetString(PyExc_TypeError, "a joint state must be a tuple (angle, rate, ...)");
            goto fail;
        }
        PyObject *a = PyTuple_GET_ITEM(s, 0), *b = PyTuple_GET_ITEM(s, 1);
        Py_INCREF(a);
        Py_INCREF(b);
        PyList_SET_ITEM(q, i, a);
        PyList_SET_ITEM(qd, i, b);
    }
    return Py_BuildValue("(NN)", q, qd);
fail:
    Py_XDECREF(q);
    Py_XDECREF(qd);
    return NULL;
}

PyDoc_STRVAR(contact_forces_doc,
"contact_forces(points, left, right, fl, fr, other) -> (fl, fr, other)\n\n"
"NaoSim.contacts' loop over one ground's p.getContactPoints: the normal forces\n"
"(entry 9) of the points on link `left` and `right` added to fl and fr in\n"
"order; other becomes True at a point on any other link.");

static PyObject *contact_forces(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6 || !PyTuple_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "contact_forces() takes (points, left, right, fl, fr, other)");
        return NULL;
    }
    long lf = PyLong_AsLong(args[1]), rf = PyLong_AsLong(args[2]);
    double fl = PyFloat_AsDouble(args[3]), fr = PyFloat_AsDouble(args[4]);
    int other = PyObject_IsTrue(args[5]);
    if (PyErr_Occurred() || other < 0)
        return NULL;
    PyObject *points = args[0];
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(points); i++) {
        PyObject *cp = PyTuple_GET_ITEM(points, i);
        if (!PyTuple_Check(cp) || PyTuple_GET_SIZE(cp) < 10) {
            PyErr_SetString(PyExc_TypeError, "a contact point must be a tuple of >= 10 entries");
            return NULL;
        }
        long link = PyLong_AsLong(PyTuple_GET_ITEM(cp, 3));
        if (link == -1 && PyErr_Occurred())
            return NULL;
        if (link == lf || link == rf) {
            double f = PyFloat_AsDouble(PyTuple_GET_ITEM(cp, 9));
            if (f == -1.0 && PyErr_Occurred())
                return NULL;
            if (link == lf)
                fl += f;
            else
                fr += f;
        } else {
            other = 1;
        }
    }
    return Py_BuildValue("(ddO)", fl, fr, other ? Py_True : Py_False);
}

#define N_CONSTS 9
static PyObject *s_forward, *s_drift, *s_gyro, *s_fall; /* the reward terms' names */

PyDoc_STRVAR(after_physics_doc,
"after_physics(pos, orn, lin, ang, lin_prev, last_pos, issued, gyro_int, other, x0, y0, consts)\n"
"    -> (status, axes, gyro_int, accel, pos, issued, increments)\n\n"
"Trial.cycle after the physics substeps: the torso axes (robot.torso_axes), the\n"
"blow-up and fall checks, the roll-rate integral, the accelerometer and the\n"
"increments of the reward terms (a dict). status: 0 going on, 1 fallen, 2 blown\n"
"up; pos: the torso position the trial keeps (last_pos at a blow-up).\n"
"consts: (dt, ground_z, fall_height, cos_fall_tilt, c1, c2, fall_penalty, blowup_speed,\n"
"gravity).");

static PyObject *after_physics(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "after_physics() takes 12 arguments");
        return NULL;
    }
    double pos[3], orn[4], lin[3], ang[3], lp[3], issued[4], c[N_CONSTS];
    if (floats(args[0], pos, 3, "pos") < 0 || floats(args[1], orn, 4, "orn") < 0 ||
        floats(args[2], lin, 3, "lin") < 0 || floats(args[3], ang, 3, "ang") < 0 ||
        floats(args[4], lp, 3, "lin_prev") < 0 || floats(args[6], issued, 4, "issued") < 0 ||
        floats(args[11], c, N_CONSTS, "consts") < 0)
        return NULL;
    double gyro_int = PyFloat_AsDouble(args[7]);
    int other = PyObject_IsTrue(args[8]);
    double x0 = PyFloat_AsDouble(args[9]), y0 = PyFloat_AsDouble(args[10]);
    if (PyErr_Occurred() || other < 0)
        return NULL;
    double dt = c[0], ground_z = c[1], fall_height = c[2], cos_fall_tilt = c[3];
    double c1 = c[4], c2 = c[5], fall_penalty = c[6], blowup = c[7], gravity = c[8];
    /* torso_axes(orn) */
    double x = orn[0], y = orn[1], z = orn[2], w = orn[3];
    double ax[3] = {1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)};
    double az[3] = {2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)};
    double roll_rate = ang[0] * ax[0] + ang[1] * ax[1] + ang[2] * ax[2];
    int status = 0;
    PyObject *kept = args[0]; /* the position object the trial keeps */
    if (!(isfinite(pos[2]) && isfinite(roll_rate) &&
          fabs(lin[0]) + fabs(lin[1]) + fabs(lin[2]) < blowup && fabs(roll_rate) < blowup)) {
        status = 2;
        kept = args[5];
        if (floats(kept, pos, 3, "last_pos") < 0)
            return NULL;
    } else {
        gyro_int += fabs(roll_rate) * dt;
        if (pos[2] - ground_z < fall_height || az[2] < cos_fall_tilt || other)
            status = 1;
    }
    double accel[3] = {(lin[0] - lp[0]) / dt, (lin[1] - lp[1]) / dt, (lin[2] - lp[2]) / dt + gravity};
    double inc[4];
    inc[0] = (pos[0] - x0) - issued[0];
    inc[1] = -c1 * fabs(pos[1] - y0) - issued[1];
    inc[2] = -c2 * gyro_int - issued[2];
    inc[3] = (status ? -fall_penalty : 0.0) - issued[3];
    double now[4] = {issued[0] + inc[0], issued[1] + inc[1], issued[2] + inc[2], issued[3] + inc[3]};
    PyObject *increments = PyDict_New();
    if (!increments)
        return NULL;
    PyObject *names[4] = {s_forward, s_drift, s_gyro, s_fall};
    for (int i = 0; i < 4; i++) {
        PyObject *v = PyFloat_FromDouble(inc[i]);
        if (!v || PyDict_SetItem(increments, names[i], v) < 0) {
            Py_XDECREF(v);
            Py_DECREF(increments);
            return NULL;
        }
        Py_DECREF(v);
    }
    return Py_BuildValue("(i((ddd)(ddd))d[ddd]ONN)", status, ax[0], ax[1], ax[2], az[0], az[1],
                         az[2], gyro_int, accel[0], accel[1], accel[2], kept, list_of(now, 4),
                         increments);
}


PyDoc_STRVAR(residual_action_doc,
"residual_action(action, scales) -> (residual, clipped) or None\n\n"
"NaoWalkResidualEnv.step's action check, clip to [-1, 1] and scaling, for a\n"
"1-d native float32 or float64 buffer (an ndarray) of len(scales) finite\n"
"entries: the scaled residual list and whether any entry was clipped. None\n"
"for anything else, which the Python's checks then handle (and refuse).");

static PyObject *residual_action(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || !PyList_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "residual_action() takes (action, list of scales)");
        return NULL;
    }
    double scales[N_RES], a[N_RES];
    Py_ssize_t n = PyList_GET_SIZE(args[1]);
    if (n > N_RES) {
        PyErr_SetString(PyExc_TypeError, "residual_action(): too many scales");
        return NULL;
    }
    if (floats(args[1], scales, n, "scales") < 0)
        return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(args[0], &view, PyBUF_RECORDS_RO) < 0) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    int single = view.format && strcmp(view.format, "f") == 0;
    int dbl = view.format && strcmp(view.format, "d") == 0;
    int ok = (single || dbl) && view.ndim == 1 && view.shape[0] == n;
    for (Py_ssize_t i = 0; ok && i < n; i++) {
        const char *at = (const char *)view.buf + i * view.strides[0];
        double v = single ? (double)*(const float *)at : *(const double *)at;
        ok = isfinite(v);
        a[i] = v;
    }
    PyBuffer_Release(&view);
    if (!ok)
        Py_RETURN_NONE;
    int clipped = 0;
    for (Py_ssize_t i = 0; i < n; i++)
        if (a[i] > 1.0 || a[i] < -1.0)
            clipped = 1;
    for (Py_ssize_t i = 0; i < n; i++) {
        double v = a[i];
        if (clipped)
            v = v < -1.0 ? -1.0 : (v > 1.0 ? 1.0 : v);
        a[i] = v * scales[i];
    }
    PyObject *residual = list_of(a, n);
    if (!residual)
        return NULL;
    return Py_BuildValue("(NO)", residual, clipped ? Py_True : Py_False);
}

static PyMethodDef methods[] = {
    {"targets", (PyCFunction)(void (*)(void))targets, METH_FASTCALL, targets_doc},
    {"pd", (PyCFunction)(void (*)(void))pd, METH_FASTCALL, pd_doc},
    {"cpg_step", (PyCFunction)(void (*)(void))cpg_step, METH_FASTCALL, cpg_step_doc},
    {"observation", (PyCFunction)(void (*)(void))observation, METH_FASTCALL, observation_doc},
    {"joint_split", (PyCFunction)(void (*)(void))joint_split, METH_FASTCALL, joint_split_doc},
    {"contact_forces", (PyCFunction)(void (*)(void))contact_forces, METH_FASTCALL,
     contact_forces_doc},
    {"after_physics", (PyCFunction)(void (*)(void))after_physics, METH_FASTCALL,
     after_physics_doc},
    {"residual_action", (PyCFunction)(void (*)(void))residual_action, METH_FASTCALL,
     residual_action_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef moduledef = {
    PyModuleDef_HEAD_INIT, "_cycle",
    "The controller's per-cycle arithmetic, compiled (the same bits as the Python).", -1, methods,
};

/* a float attribute of a module */
static int get_float(PyObject *mod, const char *name, double *out)
{
    PyObject *v = PyObject_GetAttrString(mod, name);
    if (!v)
        return -1;
    *out = PyFloat_AsDouble(v);
    Py_DECREF(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

PyMODINIT_FUNC PyInit__cycle(void)
{
    PyObject *math = PyImport_ImportModule("math");
    if (!math)
        return NULL;
    py_hypot = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    if (!py_hypot)
        return NULL;
    /* the constants of nao_walk_env.ik, read from it: one source of truth */
    PyObject *ik = PyImport_ImportModule("nao_walk_env.ik");
    if (!ik)
        return NULL;
    int bad = get_float(ik, "L1", &L1) || get_float(ik, "L2", &L2) ||
              get_float(ik, "THIGH_OFFSET", &THIGH_OFFSET) ||
              get_float(ik, "REACH_MAX", &REACH_MAX) || get_float(ik, "REACH_MIN", &REACH_MIN) ||
              get_float(ik, "_L1_SQ", &L1_SQ) || get_float(ik, "_L2_SQ", &L2_SQ) ||
              get_float(ik, "_TWO_L1", &TWO_L1) ||
              get_float(ik, "_L1_SQ_PLUS_L2_SQ", &L1_SQ_PLUS_L2_SQ) ||
              get_float(ik, "_TWO_L1_L2", &TWO_L1_L2) ||
              get_float(ik, "ANKLE_TO_SOLE", &ANKLE_TO_SOLE);
    Py_DECREF(ik);
    TWO_PI = 2.0 * PI;
    if (bad)
        return NULL;
    s_forward = PyUnicode_InternFromString("reward_forward");
    s_drift = PyUnicode_InternFromString("reward_drift");
    s_gyro = PyUnicode_InternFromString("reward_gyro");
    s_fall = PyUnicode_InternFromString("reward_fall");
    if (!s_forward || !s_drift || !s_gyro || !s_fall)
        return NULL;
    return PyModule_Create(&moduledef);
}
