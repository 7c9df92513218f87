/* A follower's answer to a plain scan in C: the scan read straight from its msgpack bytes, and the
 * gradient step (11) of the spacing or line cost clamped by (1) and (2). The same float operations,
 * in the same order, as robot_agent/costs.py and constraints.py, and Python's own math.hypot, so the
 * same bits (tests/test_fast_answer.py holds them equal); robot_agent/fast_answer.py decides when it
 * applies.
 *
 * Why C: a robot's Python per answer (decode, steering) costs 0.05 ms on warm caches but about
 * 0.1 ms more in a run of hundreds of robots sharing two cores, where every answer starts cold
 * (docs/performance.md). This touches a few KB of code instead of the interpreter's.
 *
 * Anything not plain (another shape, a type, a limit, a neighbour on top of the robot) returns None:
 * the Python path then decodes and steers, and says what is wrong. So this never accepts a scan the
 * Python decoder refuses, and never steers one the Python steering would steer differently.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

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

/* ---- msgpack, the few forms a scan uses; 0 = not that form (the caller gives up), 1 = read */

typedef struct { const unsigned char *p, *end; } reader_t;

static int take(reader_t *r, size_t n, const unsigned char **at) {
    if ((size_t)(r->end - r->p) < n) return 0;
    *at = r->p;
    r->p += n;
    return 1;
}

static uint64_t big_endian(const unsigned char *b, size_t n) {
    uint64_t v = 0;
    for (size_t i = 0; i < n; i++) v = (v << 8) | b[i];
    return v;
}

/* An integer in [0, 2^63 - 1] (swarm_contract.wire_fields._int's default range). */
static int read_count(reader_t *r, int64_t *out) {
    const unsigned char *b;
    if (!take(r, 1, &b)) return 0;
    unsigned t = b[0];
    if (t <= 0x7f) { *out = t; return 1; }
    size_t n = t == 0xcc ? 1 : t == 0xcd ? 2 : t == 0xce ? 4 : t == 0xcf ? 8 : 0;
    int is_signed = 0;
    if (n == 0) {
        n = t == 0xd0 ? 1 : t == 0xd1 ? 2 : t == 0xd2 ? 4 : t == 0xd3 ? 8 : 0;
        is_signed = 1;
    }
    if (n == 0 || !take(r, n, &b)) return 0;
    uint64_t v = big_endian(b, n);
    if (is_signed && n < 8 && (v >> (8 * n - 1))) return 0;    /* negative */
    if (v > (uint64_t)INT64_MAX) return 0;                      /* negative int64, or above 2^63 - 1 */
    *out = (int64_t)v;
    return 1;
}

/* A finite number, int or float, as a double (wire_fields._float: float(value)). */
static int read_number(reader_t *r, double *out) {
    const unsigned char *b;
    if (r->p >= r->end) return 0;
    unsigned t = r->p[0];
    if (t == 0xcb || t == 0xca) {
        r->p++;
        if (!take(r, t == 0xcb ? 8 : 4, &b)) return 0;
        if (t == 0xcb) {
            uint64_t bits = big_endian(b, 8);
            memcpy(out, &bits, 8);
        } else {
            uint32_t bits = (uint32_t)big_endian(b, 4);
            float f;
            memcpy(&f, &bits, 4);
            *out = (double)f;
        }
        return isfinite(*out);
    }
    if (t >= 0xe0) { r->p++; *out = (double)(int8_t)t; return 1; }    /* negative fixint */
    if (t == 0xd0 || t == 0xd1 || t == 0xd2 || t == 0xd3) {
        size_t n = t == 0xd0 ? 1 : t == 0xd1 ? 2 : t == 0xd2 ? 4 : 8;
        r->p++;
        if (!take(r, n, &b)) return 0;
        uint64_t v = big_endian(b, n);
        if (n < 8 && (v >> (8 * n - 1))) v |= ~(uint64_t)0 << (8 * n);     /* sign-extend */
        *out = (double)(int64_t)v;
        return 1;
    }
    int64_t v;
    if (!read_count(r, &v)) return 0;
    *out = (double)v;
    return 1;
}

static int read_header(reader_t *r, unsigned fix_lo, unsigned fix_bits, unsigned t16, unsigned t32,
                       size_t *len) {
    const unsigned char *b;
    if (!take(r, 1, &b)) return 0;
    unsigned t = b[0];
    if ((t & ~((1u << fix_bits) - 1)) == fix_lo) { *len = t & ((1u << fix_bits) - 1); return 1; }
    size_t n = t == t16 ? 2 : t == t32 ? 4 : 0;
    if (n == 0 || !take(r, n, &b)) return 0;
    *len = (size_t)big_endian(b, n);
    return 1;
}

static int read_array(reader_t *r, size_t *len) { return read_header(r, 0x90, 4, 0xdc, 0xdd, len); }
static int read_map(reader_t *r, size_t *len) { return read_header(r, 0x80, 4, 0xde, 0xdf, len); }

static int read_str(reader_t *r, const unsigned char **s, size_t *len) {
    const unsigned char *b;
    if (r->p >= r->end) return 0;
    unsigned t = r->p[0];
    if ((t & 0xe0) == 0xa0) {
        r->p++;
        *len = t & 0x1f;
    } else if (t == 0xd9) {
        r->p++;
        if (!take(r, 1, &b)) return 0;
        *len = b[0];
    } else if (t == 0xda || t == 0xdb) {
        r->p++;
        if (!take(r, t == 0xda ? 2 : 4, &b)) return 0;
        *len = (size_t)big_endian(b, t == 0xda ? 2 : 4);
    } else {
        return 0;
    }
    return take(r, *len, s);
}

static int is_key(const unsigned char *s, size_t len, const char *key) {
    return len == strlen(key) && memcmp(s, key, len) == 0;
}

/* scan_view(payload, version, max_bytes, max_array) -> (slot, seq, t_s, fix, points) or None.
 * A plain 2-D scan: a map of exactly v, type, slot, seq, t_s, points, fix (no ranges), each once;
 * points packed as 2n native doubles in a bytes object, fix a tuple. */
static PyObject *scan_view(PyObject *self, PyObject *args) {
    Py_buffer buf;
    long version;
    Py_ssize_t max_bytes, max_array;
    if (!PyArg_ParseTuple(args, "y*lnn", &buf, &version, &max_bytes, &max_array)) return NULL;
    PyObject *result = NULL, *points = NULL;
    reader_t r = {buf.buf, (const unsigned char *)buf.buf + buf.len};
    int64_t v = -1, slot = 0, seq = 0;
    double t_s = 0.0, fix[2] = {0.0, 0.0};
    unsigned seen = 0;
    size_t fields;
    if (buf.len > max_bytes || !read_map(&r, &fields) || fields != 7) goto plain_no;
    for (size_t f = 0; f < fields; f++) {
        const unsigned char *key;
        size_t len;
        unsigned bit;
        if (!read_str(&r, &key, &len)) goto plain_no;
        if (is_key(key, len, "v")) {
            bit = 1;
            if (!read_count(&r, &v) || v != version) goto plain_no;
        } else if (is_key(key, len, "type")) {
            const unsigned char *s;
            size_t n;
            bit = 2;
            if (!read_str(&r, &s, &n) || !is_key(s, n, "scan")) goto plain_no;
        } else if (is_key(key, len, "slot")) {
            bit = 4;
            if (!read_count(&r, &slot)) goto plain_no;
        } else if (is_key(key, len, "seq")) {
            bit = 8;
            if (!read_count(&r, &seq)) goto plain_no;
        } else if (is_key(key, len, "t_s")) {
            bit = 16;
            if (!read_number(&r, &t_s)) goto plain_no;
        } else if (is_key(key, len, "fix")) {
            size_t n;
            bit = 32;
            if (!read_array(&r, &n) || n != 2 || !read_number(&r, &fix[0]) || !read_number(&r, &fix[1]))
                goto plain_no;
        } else if (is_key(key, len, "points")) {
            size_t n;
            bit = 64;
            if (points != NULL || !read_array(&r, &n) || n > (size_t)max_array) goto plain_no;
            points = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(2 * n * sizeof(double)));
            if (points == NULL) goto done;
            double *xy = (double *)PyBytes_AS_STRING(points);
            for (size_t i = 0; i < n; i++) {
                size_t d;
                if (!read_array(&r, &d) || d != 2 || !read_number(&r, &xy[2 * i]) ||
                    !read_number(&r, &xy[2 * i + 1]))
                    goto plain_no;
            }
        } else {
            goto plain_no;
        }
        if (seen & bit) goto plain_no;      /* a key twice: the Python decoder keeps the last */
        seen |= bit;
    }
    if (seen != 127 || r.p != r.end) goto plain_no;
    result = Py_BuildValue("(LLd(dd)O)", (long long)slot, (long long)seq, t_s, fix[0], fix[1], points);
    goto done;
plain_no:
    result = Py_NewRef(Py_None);
done:
    Py_XDECREF(points);
    PyBuffer_Release(&buf);
    return result;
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
    {"scan_view", scan_view, METH_VARARGS,
     "scan_view(payload, version, max_bytes, max_array) -> (slot, seq, t_s, fix, points) or None"},
    {"spacing_step", spacing_step, METH_VARARGS, "spacing_step(points, d0, gamma, dm) -> (x, y) or None"},
    {"line_step", line_step, METH_VARARGS,
     "line_step(points, d1, beta, ex, ey, cos_ahead, half_plane, gamma, dm) -> (x, y) or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_answer", NULL, -1, methods};

PyMODINIT_FUNC PyInit__answer(void) {
    PyObject *math = PyImport_ImportModule("math");
    if (math == NULL) return NULL;
    hypot_fn = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    if (hypot_fn == NULL) return NULL;
    return PyModule_Create(&module);
}
