/* ODE as rcssserver3d configures it: the world, the Nao's bodies and hinges,
 * the grounds, and the per-step loop (motor commands, drag, collide, contact
 * joints, dWorldStep) in C, so a 20 ms step costs ODE's time and little more.
 *
 * The Python binding (nao_walk_env/sim/ode_sim.py) builds the model from the
 * shipped URDF and passes SimSpark's settings (docs/reference/simspark_physics.md);
 * this module only holds the numbers it is given. One World per simulation.
 *
 * Per physics step (World.step):
 *   1. the hinge velocity servos take the command in force (dParamVel, clamped
 *      to +-vmax; dParamFMax the torque limit); with command_delay = 1 the command
 *      in force during cycle k is the one sent during cycle k - 1 (SimSpark's
 *      order: a command sent in reply to a percept acts one cycle later);
 *   2. drag: F = -k_lin v, T = -k_ang w on every robot body (SimSpark's DragController);
 *   3. a push, if one is due (first step of the cycle only);
 *   4. collide every robot geom with every active ground geom, at most
 *      max_contacts contacts per pair (SimSpark: 4); no robot-robot pair
 *      (SimSpark disables inner collision); one contact joint each, with the
 *      surface given (mu may be dInfinity: no Coulomb limit; force-dependent slip);
 *   5. dWorldStep(h) (ODE's direct LCP solver, as SimSpark; never QuickStep);
 *   6. the feet's normal forces summed from the contact joints' feedback; the
 *      contact group emptied.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#include <ode/ode.h>

#define MAX_BODIES 32
#define MAX_JOINTS 32
#define MAX_GEOMS 64
#define MAX_CONTACT_JOINTS 512

typedef struct {
    PyObject_HEAD
    dWorldID world;
    dJointGroupID contact_group;
    dBodyID bodies[MAX_BODIES];
    int n_bodies;
    dJointID joints[MAX_JOINTS];
    dJointFeedback joint_fb[MAX_JOINTS];
    int n_joints;
    double vmax[MAX_JOINTS];  /* the effector's clamp of each hinge (rad/s) */
    double cmd_pending[MAX_JOINTS];  /* the last command() */
    double cmd_queued[MAX_JOINTS];   /* with delay 1: the command of the last cycle */
    int command_delay;
    dGeomID geoms[MAX_GEOMS];
    int geom_robot[MAX_GEOMS];  /* 1: a robot geom (has a body), 0: a ground geom */
    int geom_foot[MAX_GEOMS];   /* 0 not a foot, 1 left, 2 right */
    int geom_active[MAX_GEOMS];
    int n_geoms;
    dHeightfieldDataID hfields[8];
    int n_hfields;
    dSurfaceParameters surface;
    int max_contacts;
    double drag_lin, drag_ang;
    double h;
    dJointFeedback contact_fb[MAX_CONTACT_JOINTS];
    int contact_geom[MAX_CONTACT_JOINTS]; /* robot geom of each contact joint */
    double contact_normal[MAX_CONTACT_JOINTS][3];
    int n_contacts;
    int pair_max;  /* most contacts of one pair in the last step */
    double left_force, right_force;
    int other_contact;
    double push[3];
    int has_push;
} World;

static int ode_ready = 0;

static void ensure_thread(void)
{
    /* ODE keeps per-thread collision data: allocate it for whichever thread steps */
    dAllocateODEDataForThread(dAllocateMaskAll);
}

static void World_dealloc(World *self)
{
    if (self->world) {
        ensure_thread();
        for (int i = 0; i < self->n_geoms; i++)
            dGeomDestroy(self->geoms[i]);
        for (int i = 0; i < self->n_hfields; i++)
            dGeomHeightfieldDataDestroy(self->hfields[i]);
        dJointGroupDestroy(self->contact_group);
        dWorldDestroy(self->world);
        self->world = NULL;
    }
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int World_init(World *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"step", "gravity", "erp", "cfm", "surface_layer", "drag_linear",
                             "drag_angular", "max_contacts", "command_delay", "auto_disable",
                             NULL};
    double step = 0.02, g = -9.81, erp = 0.2, cfm = 1e-5, layer = 0.001, dl = 0.0, da = 0.0;
    int maxc = 4, delay = 1, adis = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "|dddddddiip", kwlist, &step, &g, &erp, &cfm,
                                     &layer, &dl, &da, &maxc, &delay, &adis))
        return -1;
    if (maxc < 1 || maxc > 16 || delay < 0 || delay > 1 || !(step > 0)) {
        PyErr_SetString(PyExc_ValueError,
                        "max_contacts must be 1-16, command_delay 0 or 1, step > 0");
        return -1;
    }
    if (!ode_ready) {
        dInitODE2(0);
        ode_ready = 1;
    }
    ensure_thread();
    self->world = dWorldCreate();
    self->contact_group = dJointGroupCreate(0);
    dWorldSetGravity(self->world, 0, 0, g);
    dWorldSetERP(self->world, erp);
    dWorldSetCFM(self->world, cfm);
    dWorldSetContactSurfaceLayer(self->world, layer);
    dWorldSetAutoDisableFlag(self->world, adis);
    self->h = step;
    self->drag_lin = dl;
    self->drag_ang = da;
    self->max_contacts = maxc;
    self->command_delay = delay;
    memset(&self->surface, 0, sizeof(self->surface));
    self->surface.mode = dContactSoftERP | dContactSoftCFM | dContactSlip1 | dContactSlip2;
    self->surface.mu = dInfinity;
    return 0;
}

static int parse_vec(PyObject *seq, double *out, Py_ssize_t n, const char *what)
{
    PyObject *f = PySequence_Fast(seq, what);
    if (!f)
        return -1;
    if (PySequence_Fast_GET_SIZE(f) != n) {
        Py_DECREF(f);
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, n);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(f, i));
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(f);
            return -1;
        }
    }
    Py_DECREF(f);
    return 0;
}

/* add_body(pos, mass, (ixx, iyy, izz, ixy, ixz, iyz)) -> index; at identity rotation */
static PyObject *World_add_body(World *self, PyObject *args)
{
    PyObject *pos_o, *inertia_o;
    double mass, pos[3], I[6];
    if (!PyArg_ParseTuple(args, "OdO", &pos_o, &mass, &inertia_o))
        return NULL;
    if (parse_vec(pos_o, pos, 3, "pos") < 0 || parse_vec(inertia_o, I, 6, "inertia") < 0)
        return NULL;
    if (self->n_bodies >= MAX_BODIES)
        return PyErr_Format(PyExc_RuntimeError, "at most %d bodies", MAX_BODIES);
    dBodyID b = dBodyCreate(self->world);
    dMass m;
    dMassSetParameters(&m, mass, 0, 0, 0, I[0], I[1], I[2], I[3], I[4], I[5]);
    dBodySetMass(b, &m);
    dBodySetPosition(b, pos[0], pos[1], pos[2]);
    self->bodies[self->n_bodies] = b;
    return PyLong_FromLong(self->n_bodies++);
}

/* set_mass(body, mass, (ixx, iyy, izz, ixy, ixz, iyz)) */
static PyObject *World_set_mass(World *self, PyObject *args)
{
    int i;
    double mass, I[6];
    PyObject *inertia_o;
    if (!PyArg_ParseTuple(args, "idO", &i, &mass, &inertia_o))
        return NULL;
    if (i < 0 || i >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", i);
    if (parse_vec(inertia_o, I, 6, "inertia") < 0)
        return NULL;
    dMass m;
    dMassSetParameters(&m, mass, 0, 0, 0, I[0], I[1], I[2], I[3], I[4], I[5]);
    dBodySetMass(self->bodies[i], &m);
    Py_RETURN_NONE;
}

static int add_geom(World *self, dGeomID g, int body, int foot)
{
    if (self->n_geoms >= MAX_GEOMS) {
        dGeomDestroy(g);
        PyErr_Format(PyExc_RuntimeError, "at most %d geoms", MAX_GEOMS);
        return -1;
    }
    int k = self->n_geoms++;
    self->geoms[k] = g;
    self->geom_robot[k] = body >= 0;
    self->geom_foot[k] = foot;
    self->geom_active[k] = 1;
    return k;
}

/* add_box(body or -1, (lx, ly, lz), offset or position, foot) -> geom index */
static PyObject *World_add_box(World *self, PyObject *args)
{
    int body, foot = 0;
    PyObject *size_o, *off_o;
    double s[3], off[3];
    if (!PyArg_ParseTuple(args, "iOO|i", &body, &size_o, &off_o, &foot))
        return NULL;
    if (parse_vec(size_o, s, 3, "size") < 0 || parse_vec(off_o, off, 3, "offset") < 0)
        return NULL;
    if (body >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", body);
    dGeomID g = dCreateBox(0, s[0], s[1], s[2]);
    if (body >= 0) {
        dGeomSetBody(g, self->bodies[body]);
        dGeomSetOffsetPosition(g, off[0], off[1], off[2]);
    } else {
        dGeomSetPosition(g, off[0], off[1], off[2]);
    }
    int k = add_geom(self, g, body, foot);
    return k < 0 ? NULL : PyLong_FromLong(k);
}

/* add_sphere(body, radius, offset) -> geom index */
static PyObject *World_add_sphere(World *self, PyObject *args)
{
    int body;
    double r, off[3];
    PyObject *off_o;
    if (!PyArg_ParseTuple(args, "idO", &body, &r, &off_o))
        return NULL;
    if (parse_vec(off_o, off, 3, "offset") < 0)
        return NULL;
    if (body < 0 || body >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", body);
    dGeomID g = dCreateSphere(0, r);
    dGeomSetBody(g, self->bodies[body]);
    dGeomSetOffsetPosition(g, off[0], off[1], off[2]);
    int k = add_geom(self, g, body, 0);
    return k < 0 ? NULL : PyLong_FromLong(k);
}

/* add_capsule(body, radius, length, offset) -> geom index: its axis along the body's z */
static PyObject *World_add_capsule(World *self, PyObject *args)
{
    int body;
    double r, len, off[3];
    PyObject *off_o;
    if (!PyArg_ParseTuple(args, "iddO", &body, &r, &len, &off_o))
        return NULL;
    if (parse_vec(off_o, off, 3, "offset") < 0)
        return NULL;
    if (body < 0 || body >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", body);
    dGeomID g = dCreateCapsule(0, r, len);
    dGeomSetBody(g, self->bodies[body]);
    dGeomSetOffsetPosition(g, off[0], off[1], off[2]);
    int k = add_geom(self, g, body, 0);
    return k < 0 ? NULL : PyLong_FromLong(k);
}

/* add_plane(z) -> geom index: the plane z = const, normal up */
static PyObject *World_add_plane(World *self, PyObject *args)
{
    double z;
    if (!PyArg_ParseTuple(args, "d", &z))
        return NULL;
    int k = add_geom(self, dCreatePlane(0, 0, 0, 1, z), -1, 0);
    return k < 0 ? NULL : PyLong_FromLong(k);
}

/* add_heightfield(bytes of float64 heights [y][x] (ny rows of nx), nx, ny, cell, thickness)
 * -> geom index. ODE's heightfield is y-up in its own frame: the geom is turned
 * so its height axis is world z; its depth axis is then world -y, so the rows are
 * given to ODE last first. */
static PyObject *World_add_heightfield(World *self, PyObject *args)
{
    Py_buffer buf;
    int nx, ny;
    double cell, thickness;
    if (!PyArg_ParseTuple(args, "y*iidd", &buf, &nx, &ny, &cell, &thickness))
        return NULL;
    if (buf.len != (Py_ssize_t)nx * ny * (Py_ssize_t)sizeof(double) || nx < 2 || ny < 2) {
        PyBuffer_Release(&buf);
        return PyErr_Format(PyExc_ValueError, "heights: expected %d x %d float64", ny, nx);
    }
    if (self->n_hfields >= 8) {
        PyBuffer_Release(&buf);
        return PyErr_Format(PyExc_RuntimeError, "at most 8 heightfields");
    }
    const double *h = (const double *)buf.buf;
    double *flipped = (double *)PyMem_Malloc(sizeof(double) * nx * ny);
    if (!flipped) {
        PyBuffer_Release(&buf);
        return PyErr_NoMemory();
    }
    double lo = h[0], hi = h[0];
    for (int r = 0; r < ny; r++)
        for (int c = 0; c < nx; c++) {
            double v = h[(ny - 1 - r) * nx + c];
            flipped[r * nx + c] = v;
            lo = v < lo ? v : lo;
            hi = v > hi ? v : hi;
        }
    PyBuffer_Release(&buf);
    dHeightfieldDataID d = dGeomHeightfieldDataCreate();
    /* copy = 1: ODE keeps its own copy of the samples */
    dGeomHeightfieldDataBuildDouble(d, flipped, 1, (nx - 1) * cell, (ny - 1) * cell, nx, ny,
                                    1.0, 0.0, thickness, 0);
    dGeomHeightfieldDataSetBounds(d, lo, hi);
    PyMem_Free(flipped);
    dGeomID g = dCreateHeightfield(0, d, 1);
    dMatrix3 R;
    dRFromAxisAndAngle(R, 1, 0, 0, M_PI / 2);  /* local y (heights) -> world z */
    dGeomSetRotation(g, R);
    self->hfields[self->n_hfields++] = d;
    int k = add_geom(self, g, -1, 0);
    return k < 0 ? NULL : PyLong_FromLong(k);
}

/* place_ground(geom, x, y, z, active): a plane takes z as its height */
static PyObject *World_place_ground(World *self, PyObject *args)
{
    int k, active;
    double x, y, z;
    if (!PyArg_ParseTuple(args, "idddp", &k, &x, &y, &z, &active))
        return NULL;
    if (k < 0 || k >= self->n_geoms || self->geom_robot[k])
        return PyErr_Format(PyExc_IndexError, "no ground geom %d", k);
    dGeomID g = self->geoms[k];
    if (dGeomGetClass(g) == dPlaneClass)
        dGeomPlaneSetParams(g, 0, 0, 1, z);
    else
        dGeomSetPosition(g, x, y, z);
    self->geom_active[k] = active;
    Py_RETURN_NONE;
}

/* add_hinge(child, parent, anchor, axis, lo, hi, fmax, cfm, stop_erp, stop_cfm, bounce, fudge,
 *           vmax)
 * child is ODE's body 1: the angle and rate are the child's turn about the axis
 * relative to the parent, zero at the pose the bodies have now. */
static PyObject *World_add_hinge(World *self, PyObject *args)
{
    int child, parent;
    PyObject *anchor_o, *axis_o;
    double a[3], x[3], lo, hi, fmax, cfm, serp, scfm, bounce, fudge, vmax;
    if (!PyArg_ParseTuple(args, "iiOOddddddddd", &child, &parent, &anchor_o, &axis_o, &lo, &hi,
                          &fmax, &cfm, &serp, &scfm, &bounce, &fudge, &vmax))
        return NULL;
    if (parse_vec(anchor_o, a, 3, "anchor") < 0 || parse_vec(axis_o, x, 3, "axis") < 0)
        return NULL;
    if (child < 0 || child >= self->n_bodies || parent < 0 || parent >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "hinge bodies out of range");
    if (self->n_joints >= MAX_JOINTS)
        return PyErr_Format(PyExc_RuntimeError, "at most %d joints", MAX_JOINTS);
    dJointID j = dJointCreateHinge(self->world, 0);
    dJointAttach(j, self->bodies[child], self->bodies[parent]);
    dJointSetHingeAnchor(j, a[0], a[1], a[2]);
    dJointSetHingeAxis(j, x[0], x[1], x[2]);
    /* ODE wants lo <= hi set in the order that never inverts them */
    dJointSetHingeParam(j, dParamLoStop, -dInfinity);
    dJointSetHingeParam(j, dParamHiStop, hi);
    dJointSetHingeParam(j, dParamLoStop, lo);
    dJointSetHingeParam(j, dParamFMax, fmax);
    dJointSetHingeParam(j, dParamVel, 0.0);
    dJointSetHingeParam(j, dParamCFM, cfm);
    dJointSetHingeParam(j, dParamStopERP, serp);
    dJointSetHingeParam(j, dParamStopCFM, scfm);
    dJointSetHingeParam(j, dParamBounce, bounce);
    dJointSetHingeParam(j, dParamFudgeFactor, fudge);
    int k = self->n_joints++;
    dJointSetFeedback(j, &self->joint_fb[k]);
    self->joints[k] = j;
    self->cmd_pending[k] = self->cmd_queued[k] = 0.0;
    self->vmax[k] = vmax;
    return PyLong_FromLong(k);
}

/* set_surface(mu, soft_erp, soft_cfm, slip, bounce): mu = inf: no Coulomb limit.
 * A finite mu is made a coefficient (dContactApprox1: the limit mu times the normal
 * force); without that flag ODE would bound the friction by mu newtons. SimSpark never
 * sets a finite mu: this is for the env's randomized friction only. */
static PyObject *World_set_surface(World *self, PyObject *args)
{
    double mu, erp, cfm, slip, bounce;
    if (!PyArg_ParseTuple(args, "ddddd", &mu, &erp, &cfm, &slip, &bounce))
        return NULL;
    dSurfaceParameters *s = &self->surface;
    s->mode = dContactSoftERP | dContactSoftCFM;
    if (slip > 0)
        s->mode |= dContactSlip1 | dContactSlip2;
    if (bounce > 0)
        s->mode |= dContactBounce;
    if (!isinf(mu))
        s->mode |= dContactApprox1;
    s->mu = isinf(mu) ? dInfinity : mu;
    s->soft_erp = erp;
    s->soft_cfm = cfm;
    s->slip1 = s->slip2 = slip;
    s->bounce = bounce;
    s->bounce_vel = 0.0;
    Py_RETURN_NONE;
}

static PyObject *World_set_fmax(World *self, PyObject *args)
{
    double f;
    if (!PyArg_ParseTuple(args, "d", &f))
        return NULL;
    for (int i = 0; i < self->n_joints; i++)
        dJointSetHingeParam(self->joints[i], dParamFMax, f);
    Py_RETURN_NONE;
}

/* command(velocities): the next cycle's (or, with delay 1, the one after's) servo targets */
static PyObject *World_command(World *self, PyObject *arg)
{
    if (parse_vec(arg, self->cmd_pending, self->n_joints, "command") < 0)
        return NULL;
    Py_RETURN_NONE;
}

static PyObject *World_set_push(World *self, PyObject *args)
{
    if (!PyArg_ParseTuple(args, "ddd", &self->push[0], &self->push[1], &self->push[2]))
        return NULL;
    self->has_push = 1;
    Py_RETURN_NONE;
}

static void apply_commands(World *self, const double *cmd)
{
    for (int i = 0; i < self->n_joints; i++) {
        double v = cmd[i];
        if (v > self->vmax[i])
            v = self->vmax[i];
        else if (v < -self->vmax[i])
            v = -self->vmax[i];
        dJointSetHingeParam(self->joints[i], dParamVel, v);
        if (v != 0.0)  /* SimSpark's HingeEffector wakes the joint's first body, the child */
            dBodyEnable(dJointGetBody(self->joints[i], 0));
    }
}

static void collide(World *self)
{
    dContact c[16];
    int maxc = self->max_contacts;
    self->n_contacts = 0;
    self->pair_max = 0;
    for (int r = 0; r < self->n_geoms; r++) {
        if (!self->geom_robot[r])
            continue;
        for (int gi = 0; gi < self->n_geoms; gi++) {
            if (self->geom_robot[gi] || !self->geom_active[gi])
                continue;
            int n = dCollide(self->geoms[r], self->geoms[gi], maxc, &c[0].geom, sizeof(dContact));
            if (n > self->pair_max)
                self->pair_max = n;
            for (int k = 0; k < n && self->n_contacts < MAX_CONTACT_JOINTS; k++) {
                c[k].surface = self->surface;
                dJointID j = dJointCreateContact(self->world, self->contact_group, &c[k]);
                dJointAttach(j, dGeomGetBody(self->geoms[r]), 0);
                int m = self->n_contacts++;
                dJointSetFeedback(j, &self->contact_fb[m]);
                self->contact_geom[m] = r;
                memcpy(self->contact_normal[m], c[k].geom.normal, 3 * sizeof(double));
            }
        }
    }
}

static void sum_contacts(World *self)
{
    double fl = 0.0, fr = 0.0;
    int other = 0;
    for (int m = 0; m < self->n_contacts; m++) {
        dJointFeedback *fb = &self->contact_fb[m];
        const double *nrm = self->contact_normal[m];
        double fn = fabs(fb->f1[0] * nrm[0] + fb->f1[1] * nrm[1] + fb->f1[2] * nrm[2]);
        int foot = self->geom_foot[self->contact_geom[m]];
        if (foot == 1)
            fl += fn;
        else if (foot == 2)
            fr += fn;
        else
            other = 1;
    }
    self->left_force = fl;
    self->right_force = fr;
    self->other_contact = other;
}

static int one_step(World *self)
{
    for (int i = 0; i < self->n_bodies; i++) {
        dBodyID b = self->bodies[i];
        if (self->drag_lin != 0.0) {
            const dReal *v = dBodyGetLinearVel(b);
            dBodyAddForce(b, -self->drag_lin * v[0], -self->drag_lin * v[1], -self->drag_lin * v[2]);
        }
        if (self->drag_ang != 0.0) {
            const dReal *w = dBodyGetAngularVel(b);
            dBodyAddTorque(b, -self->drag_ang * w[0], -self->drag_ang * w[1], -self->drag_ang * w[2]);
        }
    }
    if (self->has_push) {
        dBodyEnable(self->bodies[0]);
        dBodyAddForce(self->bodies[0], self->push[0], self->push[1], self->push[2]);
        self->has_push = 0;
    }
    collide(self);
    int ok = dWorldStep(self->world, self->h);
    sum_contacts(self);
    dJointGroupEmpty(self->contact_group);
    return ok;
}

/* step(n): one control cycle of n physics steps under the command in force */
static PyObject *World_step(World *self, PyObject *args)
{
    int n = 1;
    if (!PyArg_ParseTuple(args, "|i", &n))
        return NULL;
    ensure_thread();
    if (self->command_delay) {
        apply_commands(self, self->cmd_queued);
        memcpy(self->cmd_queued, self->cmd_pending, sizeof(double) * self->n_joints);
    } else {
        apply_commands(self, self->cmd_pending);
    }
    for (int k = 0; k < n; k++)
        if (!one_step(self))
            return PyErr_NoMemory();  /* dWorldStep fails only when out of memory */
    Py_RETURN_NONE;
}

static PyObject *World_joint_lists(World *self, PyObject *unused)
{
    PyObject *q = PyList_New(self->n_joints), *qd = PyList_New(self->n_joints);
    if (!q || !qd) {
        Py_XDECREF(q);
        Py_XDECREF(qd);
        return NULL;
    }
    for (int i = 0; i < self->n_joints; i++) {
        PyList_SET_ITEM(q, i, PyFloat_FromDouble(dJointGetHingeAngle(self->joints[i])));
        PyList_SET_ITEM(qd, i, PyFloat_FromDouble(dJointGetHingeAngleRate(self->joints[i])));
    }
    return Py_BuildValue("(NN)", q, qd);
}

static PyObject *World_contacts(World *self, PyObject *unused)
{
    return Py_BuildValue("(ddO)", self->left_force, self->right_force,
                         self->other_contact ? Py_True : Py_False);
}

/* base(): torso position, quaternion (x, y, z, w), linear and angular velocity (world) */
static PyObject *World_base(World *self, PyObject *unused)
{
    dBodyID b = self->bodies[0];
    const dReal *p = dBodyGetPosition(b), *q = dBodyGetQuaternion(b);
    const dReal *v = dBodyGetLinearVel(b), *w = dBodyGetAngularVel(b);
    return Py_BuildValue("((ddd)(dddd)(ddd)(ddd))", p[0], p[1], p[2], q[1], q[2], q[3], q[0],
                         v[0], v[1], v[2], w[0], w[1], w[2]);
}

/* body_pose(i): position and quaternion (x, y, z, w) of body i */
static PyObject *World_body_pose(World *self, PyObject *args)
{
    int i;
    if (!PyArg_ParseTuple(args, "i", &i))
        return NULL;
    if (i < 0 || i >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", i);
    const dReal *p = dBodyGetPosition(self->bodies[i]), *q = dBodyGetQuaternion(self->bodies[i]);
    return Py_BuildValue("((ddd)(dddd))", p[0], p[1], p[2], q[1], q[2], q[3], q[0]);
}

/* set_body(i, pos, quat (x, y, z, w), lin, ang) */
static PyObject *World_set_body(World *self, PyObject *args)
{
    int i;
    PyObject *po, *qo, *lo, *ao;
    double p[3], q[4], l[3], a[3];
    if (!PyArg_ParseTuple(args, "iOOOO", &i, &po, &qo, &lo, &ao))
        return NULL;
    if (i < 0 || i >= self->n_bodies)
        return PyErr_Format(PyExc_IndexError, "no body %d", i);
    if (parse_vec(po, p, 3, "pos") < 0 || parse_vec(qo, q, 4, "quat") < 0 ||
        parse_vec(lo, l, 3, "lin") < 0 || parse_vec(ao, a, 3, "ang") < 0)
        return NULL;
    dBodyID b = self->bodies[i];
    dQuaternion dq = {q[3], q[0], q[1], q[2]};
    dBodySetPosition(b, p[0], p[1], p[2]);
    dBodySetQuaternion(b, dq);
    dBodySetLinearVel(b, l[0], l[1], l[2]);
    dBodySetAngularVel(b, a[0], a[1], a[2]);
    dBodyEnable(b);
    Py_RETURN_NONE;
}

/* The saved state: per body 13 doubles (pos, ODE quaternion w x y z, lin, ang)
 * and its enabled flag, then the two command buffers and the last step's foot
 * readings (left, right, other); what a reset restores. */
static Py_ssize_t state_size(World *self)
{
    return (Py_ssize_t)sizeof(double) * (14 * self->n_bodies + 2 * self->n_joints + 3);
}

static PyObject *World_get_state(World *self, PyObject *unused)
{
    PyObject *out = PyBytes_FromStringAndSize(NULL, state_size(self));
    if (!out)
        return NULL;
    double *s = (double *)PyBytes_AS_STRING(out);
    for (int i = 0; i < self->n_bodies; i++) {
        dBodyID b = self->bodies[i];
        memcpy(s, dBodyGetPosition(b), 3 * sizeof(double));
        memcpy(s + 3, dBodyGetQuaternion(b), 4 * sizeof(double));
        memcpy(s + 7, dBodyGetLinearVel(b), 3 * sizeof(double));
        memcpy(s + 10, dBodyGetAngularVel(b), 3 * sizeof(double));
        s[13] = dBodyIsEnabled(b) ? 1.0 : 0.0;
        s += 14;
    }
    memcpy(s, self->cmd_pending, sizeof(double) * self->n_joints);
    memcpy(s + self->n_joints, self->cmd_queued, sizeof(double) * self->n_joints);
    s += 2 * self->n_joints;
    s[0] = self->left_force;
    s[1] = self->right_force;
    s[2] = self->other_contact;
    return out;
}

static PyObject *World_set_state(World *self, PyObject *arg)
{
    Py_buffer buf;
    if (PyObject_GetBuffer(arg, &buf, PyBUF_SIMPLE) < 0)
        return NULL;
    if (buf.len != state_size(self)) {
        PyBuffer_Release(&buf);
        return PyErr_Format(PyExc_ValueError, "state: expected %zd bytes", state_size(self));
    }
    const double *s = (const double *)buf.buf;
    for (int i = 0; i < self->n_bodies; i++) {
        dBodyID b = self->bodies[i];
        dBodySetPosition(b, s[0], s[1], s[2]);
        dQuaternion q = {s[3], s[4], s[5], s[6]};
        dBodySetQuaternion(b, q);
        dBodySetLinearVel(b, s[7], s[8], s[9]);
        dBodySetAngularVel(b, s[10], s[11], s[12]);
        dBodyEnable(b);  /* also restarts the auto-disable counters */
        if (s[13] == 0.0)
            dBodyDisable(b);
        dBodySetForce(b, 0, 0, 0);
        dBodySetTorque(b, 0, 0, 0);
        s += 14;
    }
    memcpy(self->cmd_pending, s, sizeof(double) * self->n_joints);
    memcpy(self->cmd_queued, s + self->n_joints, sizeof(double) * self->n_joints);
    s += 2 * self->n_joints;
    self->left_force = s[0];
    self->right_force = s[1];
    self->other_contact = s[2] != 0.0;
    PyBuffer_Release(&buf);
    self->has_push = 0;
    self->n_contacts = 0;
    dRandSetSeed(0);
    Py_RETURN_NONE;
}

/* motor_torques(): the torque about each hinge's axis on its child in the last step.
 * The feedback is the force and torque on the child at its centre of mass: moved
 * to the anchor (t - r x f, r from the anchor to the centre) and projected on the
 * axis, only the servo and the stops are left (ODE does not separate those two). */
static PyObject *World_motor_torques(World *self, PyObject *unused)
{
    PyObject *out = PyList_New(self->n_joints);
    if (!out)
        return NULL;
    for (int i = 0; i < self->n_joints; i++) {
        dVector3 ax, an;
        dJointGetHingeAxis(self->joints[i], ax);
        dJointGetHingeAnchor(self->joints[i], an);
        const dReal *t = self->joint_fb[i].t1, *f = self->joint_fb[i].f1;
        const dReal *c = dBodyGetPosition(dJointGetBody(self->joints[i], 0));
        double r[3] = {c[0] - an[0], c[1] - an[1], c[2] - an[2]};
        double ta[3] = {t[0] + r[1] * f[2] - r[2] * f[1], t[1] + r[2] * f[0] - r[0] * f[2],
                        t[2] + r[0] * f[1] - r[1] * f[0]};
        PyList_SET_ITEM(out, i, PyFloat_FromDouble(ta[0] * ax[0] + ta[1] * ax[1] + ta[2] * ax[2]));
    }
    return out;
}

/* settings(): what ODE holds, read back from it (for the settings tests) */
static PyObject *World_settings(World *self, PyObject *unused)
{
    dVector3 g;
    dWorldGetGravity(self->world, g);
    PyObject *hinges = PyList_New(self->n_joints);
    if (!hinges)
        return NULL;
    for (int i = 0; i < self->n_joints; i++) {
        dJointID j = self->joints[i];
        PyObject *d = Py_BuildValue(
            "{sdsdsdsdsdsdsdsdsdsd}", "lo_stop", dJointGetHingeParam(j, dParamLoStop), "hi_stop",
            dJointGetHingeParam(j, dParamHiStop), "fmax", dJointGetHingeParam(j, dParamFMax),
            "vel", dJointGetHingeParam(j, dParamVel), "cfm", dJointGetHingeParam(j, dParamCFM),
            "stop_erp", dJointGetHingeParam(j, dParamStopERP), "stop_cfm",
            dJointGetHingeParam(j, dParamStopCFM), "bounce", dJointGetHingeParam(j, dParamBounce),
            "fudge_factor", dJointGetHingeParam(j, dParamFudgeFactor), "vmax", self->vmax[i]);
        if (!d) {
            Py_DECREF(hinges);
            return NULL;
        }
        PyList_SET_ITEM(hinges, i, d);
    }
    dSurfaceParameters *s = &self->surface;
    PyObject *adis = Py_BuildValue(
        "{sdsdsisd}", "linear_threshold", dWorldGetAutoDisableLinearThreshold(self->world),
        "angular_threshold", dWorldGetAutoDisableAngularThreshold(self->world), "steps",
        dWorldGetAutoDisableSteps(self->world), "time", dWorldGetAutoDisableTime(self->world));
    if (!adis) {
        Py_DECREF(hinges);
        return NULL;
    }
    return Py_BuildValue(
        "{sdsdsdsdsds(ddd)sisNsisdsdsdsdsdsdsdsisOsisN}", "step", self->h, "erp",
        dWorldGetERP(self->world), "cfm", dWorldGetCFM(self->world), "surface_layer",
        dWorldGetContactSurfaceLayer(self->world), "contact_max_correcting_vel",
        dWorldGetContactMaxCorrectingVel(self->world), "gravity", g[0], g[1], g[2],
        "auto_disable", dWorldGetAutoDisableFlag(self->world) != 0, "auto_disable_defaults",
        adis, "max_contacts", self->max_contacts,
        "mu", s->mu, "soft_erp", s->soft_erp, "soft_cfm", s->soft_cfm, "slip1", s->slip1, "slip2",
        s->slip2, "drag_linear", self->drag_lin, "drag_angular", self->drag_ang, "contact_mode",
        s->mode, "quick_step", Py_False, "command_delay", self->command_delay, "hinges", hinges);
}

/* ground_height(x, y): the highest active ground under (x, y), by a ray from
 * z = 10 m down (NaN where there is none); for comparing floors across engines */
static PyObject *World_ground_height(World *self, PyObject *args)
{
    double x, y, best = NAN;
    if (!PyArg_ParseTuple(args, "dd", &x, &y))
        return NULL;
    ensure_thread();
    dGeomID ray = dCreateRay(0, 20.0);
    dGeomRaySet(ray, x, y, 10.0, 0.0, 0.0, -1.0);
    dContactGeom c[16];
    for (int gi = 0; gi < self->n_geoms; gi++) {
        if (self->geom_robot[gi] || !self->geom_active[gi])
            continue;
        int n = dCollide(ray, self->geoms[gi], 16, c, sizeof(dContactGeom));
        for (int k = 0; k < n; k++)
            if (isnan(best) || c[k].pos[2] > best)
                best = c[k].pos[2];
    }
    dGeomDestroy(ray);
    return PyFloat_FromDouble(best);
}

/* last_contacts(): (contact joints in the last step, most of one geom pair) */
static PyObject *World_last_contacts(World *self, PyObject *unused)
{
    return Py_BuildValue("(ii)", self->n_contacts, self->pair_max);
}

static PyMethodDef World_methods[] = {
    {"add_body", (PyCFunction)World_add_body, METH_VARARGS, "add_body(pos, mass, inertia6)"},
    {"set_mass", (PyCFunction)World_set_mass, METH_VARARGS, "set_mass(body, mass, inertia6)"},
    {"add_box", (PyCFunction)World_add_box, METH_VARARGS, "add_box(body, size, offset, foot=0)"},
    {"add_sphere", (PyCFunction)World_add_sphere, METH_VARARGS, "add_sphere(body, r, offset)"},
    {"add_capsule", (PyCFunction)World_add_capsule, METH_VARARGS,
     "add_capsule(body, r, length, offset)"},
    {"add_plane", (PyCFunction)World_add_plane, METH_VARARGS, "add_plane(z)"},
    {"add_heightfield", (PyCFunction)World_add_heightfield, METH_VARARGS,
     "add_heightfield(heights, nx, ny, cell, thickness)"},
    {"place_ground", (PyCFunction)World_place_ground, METH_VARARGS,
     "place_ground(geom, x, y, z, active)"},
    {"add_hinge", (PyCFunction)World_add_hinge, METH_VARARGS, "add_hinge(child, parent, ...)"},
    {"set_surface", (PyCFunction)World_set_surface, METH_VARARGS,
     "set_surface(mu, soft_erp, soft_cfm, slip, bounce)"},
    {"set_fmax", (PyCFunction)World_set_fmax, METH_VARARGS, "set_fmax(torque)"},
    {"command", (PyCFunction)World_command, METH_O, "command(velocities)"},
    {"set_push", (PyCFunction)World_set_push, METH_VARARGS, "set_push(fx, fy, fz)"},
    {"step", (PyCFunction)World_step, METH_VARARGS, "step(n=1)"},
    {"joint_lists", (PyCFunction)World_joint_lists, METH_NOARGS, "joint angles and rates"},
    {"contacts", (PyCFunction)World_contacts, METH_NOARGS, "foot forces, other contact"},
    {"base", (PyCFunction)World_base, METH_NOARGS, "torso pose and velocity"},
    {"body_pose", (PyCFunction)World_body_pose, METH_VARARGS, "body_pose(i)"},
    {"set_body", (PyCFunction)World_set_body, METH_VARARGS, "set_body(i, pos, quat, lin, ang)"},
    {"get_state", (PyCFunction)World_get_state, METH_NOARGS, "the state as bytes"},
    {"set_state", (PyCFunction)World_set_state, METH_O, "restore get_state()'s bytes"},
    {"motor_torques", (PyCFunction)World_motor_torques, METH_NOARGS, "hinge torques"},
    {"settings", (PyCFunction)World_settings, METH_NOARGS, "settings read back from ODE"},
    {"ground_height", (PyCFunction)World_ground_height, METH_VARARGS, "ground_height(x, y)"},
    {"last_contacts", (PyCFunction)World_last_contacts, METH_NOARGS, "(contacts, pair max)"},
    {NULL}};

static PyTypeObject WorldType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "nao_walk_env._ode.World",
    .tp_basicsize = sizeof(World),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "One ODE world configured as SimSpark's (see nao_walk_env/_ode.c)",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)World_init,
    .tp_dealloc = (destructor)World_dealloc,
    .tp_methods = World_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_ode",
                                    "ODE configured as SimSpark's (nao_walk_env.sim.ode_sim)", -1,
                                    NULL};

PyMODINIT_FUNC PyInit__ode(void)
{
    if (PyType_Ready(&WorldType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    Py_INCREF(&WorldType);
    if (PyModule_AddObject(m, "World", (PyObject *)&WorldType) < 0) {
        Py_DECREF(&WorldType);
        Py_DECREF(m);
        return NULL;
    }
    PyModule_AddStringConstant(m, "ode_config", dGetConfiguration());
    return m;
}
