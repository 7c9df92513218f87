/* A follower's step in C: the gradient step (11) of the spacing or line cost, clamped by (1) and (2),
 * on the points of a scan read by swarm_contract/_wire_fast.c. The same float operations, in the
 * same order, as robot_agent/costs.py and constraints.py, and Python's own math.hypot, so the same
 * bits (tests/test_fast_answer.py holds them equal); robot_agent/fast_answer.py decides when it
 * applies.
 *
 * Why C: a robot's Python per answer (decode, steering) costs 0.05 ms on warm caches but about
 * 0.1 ms more in a run of hundreds of robots sharing two cores, where every answer starts cold
 * (docs/performance.md). This touches a few KB of code instead of the interpreter's.
 *
 * An edge this does not take (a neighbour on top of the robot, an overflow) returns None: the
 * Python path then steers, and raises where it raises.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

static PyObject *hypot_fn;      /* math.hypot: its result, bit for bit, is the Python path's norm */

static int py_hypot(double x, double y, double *out) {
    PyObject *args[2] = {PyFloat_FromDouble(x), PyFloat_FromDouble(y)};
    PyObject *r = NULL;
    if (args[0] != NULL && args[1] != NULL) r = PyObject_Vectorcall(hypot_fn, args, 2, NULL);
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    if (r == NULL) return -1;
    *out = PyFloat_AsDouble(r);
    Py_DECREF(r);
    return 0;
}

/* ---- the steering: costs.py's gradients, steering.gradient_step, constraints.clamp_step */

#define TINY 1e-150         /* robot_agent.vec._TINY */

typedef struct { const double *xy; Py_ssize_t n; } points_t;

static int points_of(PyObject *bytes, points_t *pts) {
    if (!PyBytes_Check(bytes) || PyBytes_GET_SIZE(bytes) % (2 * sizeof(double)) != 0) {
        PyErr_SetString(PyExc_TypeError, "points: bytes of 2-D points from scan_view expected");
        return -1;
    }
    pts->xy = (const double *)PyBytes_AS_STRING(bytes);
    pts->n = PyBytes_GET_SIZE(bytes) / (Py_ssize_t)(2 * sizeof(double));
    return 0;
}

/* costs._spacing_gradient over every point but `skip`: 1 done, 0 plain no (a length at or below
 * TINY or not finite: the Python path's rescaled unit vector), -1 error. */
static int spacing_gradient(points_t pts, Py_ssize_t skip, double d, double g[2]) {
    g[0] = 0.0;
    g[1] = 0.0;
    for (Py_ssize_t k = 0; k < pts.n; k++) {
        if (k == skip) continue;
        const double x = pts.xy[2 * k], y = pts.xy[2 * k + 1];
        double length;
        if (py_hypot(x, y, &length) < 0) return -1;
        if (!(TINY < length && length < INFINITY)) return 0;
        const double pull = -2.0 * (length - d);
        g[0] += pull * (x / length);
        g[1] += pull * (y / length);
    }
    return 1;
}

/* constraints.max_step_length along unit u; the sum of two products is math.fsum's (one rounding),
 * and min / max keep the first of equals as Python's do. 1, 0 (an inner product overflowed: the
 * Python path raises), -1. */
static int max_step_length(points_t pts, const double u[2], double dm, double *allowed) {
    double farthest_behind = 0.0, nearest_ahead = INFINITY;
    for (Py_ssize_t k = 0; k < pts.n; k++) {
        const double x = pts.xy[2 * k], y = pts.xy[2 * k + 1];
        const double along = u[0] * x + u[1] * y;
        if (!isfinite(along)) return 0;
        if (along > 0.0) {
            if (along < nearest_ahead) nearest_ahead = along;
        } else {
            double behind;
            if (py_hypot(x, y, &behind) < 0) return -1;
            if (behind > farthest_behind) farthest_behind = behind;
        }
    }
    double bound = (dm - farthest_behind) / 2.0;
    if (nearest_ahead < bound) bound = nearest_ahead;
    *allowed = bound > 0.0 ? bound : 0.0;
    return 1;
}

/* steering.gradient_step then constraints.clamp_step, from the cost's gradient g. */
static PyObject *clamped(points_t pts, const double g[2], double gamma, double dm) {
    const double s[2] = {-gamma * g[0], -gamma * g[1]};
    double length, allowed;
    if (py_hypot(s[0], s[1], &length) < 0) return NULL;
    if (length == 0.0) return Py_BuildValue("(dd)", 0.0, 0.0);
    const double u[2] = {s[0] / length, s[1] / length};
    int ok = max_step_length(pts, u, dm, &allowed);
    if (ok <= 0) return ok < 0 ? NULL : Py_NewRef(Py_None);
    if (length <= allowed) return Py_BuildValue("(dd)", s[0], s[1]);
    if (allowed == 0.0) return Py_BuildValue("(dd)", 0.0, 0.0);
    return Py_BuildValue("(dd)", allowed * u[0], allowed * u[1]);
}

/* spacing_step(points, d0, gamma, dm) -> (x, y) or None: SpacingCost (eq. 6), follower_step. */
static PyObject *spacing_step(PyObject *self, PyObject *args) {
    PyObject *bytes;
    double d0, gamma, dm, g[2];
    points_t pts;
    if (!PyArg_ParseTuple(args, "Oddd", &bytes, &d0, &gamma, &dm) || points_of(bytes, &pts) < 0) return NULL;
    int ok = spacing_gradient(pts, -1, d0, g);
    if (ok <= 0) return ok < 0 ? NULL : Py_NewRef(Py_None);
    return clamped(pts, g, gamma, dm);
}

/* line_step(points, d1, beta, ex, ey, cos_ahead, half_plane, gamma, dm) -> (x, y) or None:
 * LineCost (eq. 10) with unit direction e; robot a is the nearest point ahead (half_plane: the
 * paper's x . e >= 0; else x . e >= cos_ahead |x|), ties to the smaller coordinates. */
static PyObject *line_step(PyObject *self, PyObject *args) {
    PyObject *bytes;
    double d1, beta, e[2], cos_ahead, gamma, dm, g[2];
    int half_plane;
    points_t pts;
    if (!PyArg_ParseTuple(args, "Odddddpdd", &bytes, &d1, &beta, &e[0], &e[1], &cos_ahead, &half_plane,
                          &gamma, &dm) || points_of(bytes, &pts) < 0)
        return NULL;
    Py_ssize_t a = -1;
    double best = 0.0;
    for (Py_ssize_t k = 0; k < pts.n; k++) {
        const double x = pts.xy[2 * k], y = pts.xy[2 * k + 1];
        const double along = x * e[0] + y * e[1];     /* vec.dot: one rounding, as math.fsum */
        double length;
        if (!isfinite(along)) return Py_NewRef(Py_None);
        if (py_hypot(x, y, &length) < 0) return NULL;
        if (!(half_plane ? along >= 0.0 : along >= cos_ahead * length)) continue;
        if (a < 0 || length < best ||
            (length == best && (x < pts.xy[2 * a] || (x == pts.xy[2 * a] && y < pts.xy[2 * a + 1])))) {
            a = k;
            best = length;
        }
    }
    int ok = spacing_gradient(pts, a, d1, g);
    if (ok <= 0) return ok < 0 ? NULL : Py_NewRef(Py_None);
    g[0] = beta * g[0];
    g[1] = beta * g[1];
    if (a >= 0) {
        g[0] = (d1 * e[0] - pts.xy[2 * a]) + g[0];
        g[1] = (d1 * e[1] - pts.xy[2 * a + 1]) + g[1];
    }
    return clamped(pts, g, gamma, dm);
}

static PyMethodDef methods[] = {
    {"spacing_step", spacing_step, METH_VARARGS, "spacing_step(points, d0, gamma, dm) -> (x, y) or None"},
    {"line_step", line_step, METH_VARARGS,
     "line_step(points, d1, beta, ex, ey, cos_ahead, half_plane, gamma, dm) -> (x, y) or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_answer", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__answer(void) {
    PyObject *math = PyImport_ImportModule("math");
    if (math == NULL) return NULL;
    hypot_fn = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    if (hypot_fn == NULL) return NULL;
    return PyModule_Create(&module);
}
