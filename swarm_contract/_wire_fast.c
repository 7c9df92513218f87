/* The two messages of every period read straight from their msgpack bytes: a plain scan (the robot's
 * side) and a command (the world's). The same values as swarm_contract/wire.py's decoders; anything
 * they would refuse, or any form this does not read, returns None, and the Python decoder then
 * decodes it and says what is wrong. So this never accepts what the Python decoder refuses
 * (tests/test_wire_fast.py holds the two equal, damaged messages included).
 *
 * Why C: at 1,000 robots every answer starts on cold caches, and the Python decoder's many small
 * objects and checks cost several times what they cost in a loop (docs/performance.md).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* ---- msgpack, the few forms a scan and a command use; 0 = not that form (the caller gives up), 1 = read */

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
            /* every point takes 3 bytes or more: a header beyond the payload allocates nothing */
            if (points != NULL || !read_array(&r, &n) || max_array < 0 || n > (size_t)max_array ||
                n > (size_t)(r.end - r.p) / 3)
                goto plain_no;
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


/* command_view(payload, version, max_bytes) -> (slot, lease, seq, step, compute_s, heard_at, sent_at)
 * or None: a 2-D command, a map of exactly v, type, slot, lease, seq, step, compute_s, heard_at,
 * sent_at, each once; step a tuple. */
static PyObject *command_view(PyObject *self, PyObject *args) {
    Py_buffer buf;
    long version;
    Py_ssize_t max_bytes;
    if (!PyArg_ParseTuple(args, "y*ln", &buf, &version, &max_bytes)) return NULL;
    PyObject *result;
    reader_t r = {buf.buf, (const unsigned char *)buf.buf + buf.len};
    int64_t v = -1, slot = 0, lease = 0, seq = 0;
    double step[2] = {0.0, 0.0}, compute_s = 0.0, heard_at = 0.0, sent_at = 0.0;
    unsigned seen = 0;
    size_t fields;
    if (buf.len > max_bytes || !read_map(&r, &fields) || fields != 9) goto plain_no;
    for (size_t f = 0; f < fields; f++) {
        const unsigned char *key;
        size_t len;
        unsigned bit;
        int ok;
        if (!read_str(&r, &key, &len)) goto plain_no;
        if (is_key(key, len, "v")) {
            bit = 1;
            ok = read_count(&r, &v) && v == version;
        } else if (is_key(key, len, "type")) {
            const unsigned char *s;
            size_t n;
            bit = 2;
            ok = read_str(&r, &s, &n) && is_key(s, n, "cmd");
        } else if (is_key(key, len, "slot")) {
            bit = 4;
            ok = read_count(&r, &slot);
        } else if (is_key(key, len, "lease")) {
            bit = 8;
            ok = read_count(&r, &lease);
        } else if (is_key(key, len, "seq")) {
            bit = 16;
            ok = read_count(&r, &seq);
        } else if (is_key(key, len, "step")) {
            size_t n;
            bit = 32;
            ok = read_array(&r, &n) && n == 2 && read_number(&r, &step[0]) && read_number(&r, &step[1]);
        } else if (is_key(key, len, "compute_s")) {
            bit = 64;
            ok = read_number(&r, &compute_s);
        } else if (is_key(key, len, "heard_at")) {
            bit = 128;
            ok = read_number(&r, &heard_at);
        } else if (is_key(key, len, "sent_at")) {
            bit = 256;
            ok = read_number(&r, &sent_at);
        } else {
            ok = 0;
            bit = 0;
        }
        if (!ok || (seen & bit)) goto plain_no;     /* a key twice: the Python decoder keeps the last */
        seen |= bit;
    }
    if (seen != 511 || r.p != r.end) goto plain_no;
    result = Py_BuildValue("(LLL(dd)ddd)", (long long)slot, (long long)lease, (long long)seq, step[0], step[1],
                           compute_s, heard_at, sent_at);
    PyBuffer_Release(&buf);
    return result;
plain_no:
    PyBuffer_Release(&buf);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"scan_view", scan_view, METH_VARARGS,
     "scan_view(payload, version, max_bytes, max_array) -> (slot, seq, t_s, fix, points) or None"},
    {"command_view", command_view, METH_VARARGS,
     "command_view(payload, version, max_bytes) -> (slot, lease, seq, step, compute_s, heard_at, sent_at) or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_wire_fast", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__wire_fast(void) { return PyModule_Create(&module); }
