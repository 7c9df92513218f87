/* The cone rule's visibility, one viewer at a time with an early exit: the same test as
 * world_server/sensing.py's numpy path (_padded, then _cone_hidden), without its dense blocks.
 *
 * Why C: in a dense swarm (scenarios/scale.toml contracts to ~190 robots in range of each) the
 * dense test is ~36,000 pair tests per viewer, most of them spent on robots already hidden,
 * and numpy cannot stop early. Here each candidate stops at its first hider, nearest first
 * (the nearest cast the widest cones): about 20 tests per candidate (docs/performance.md).
 *
 * cone_visible(x, ia, ib, dist, out, n, dim, P, r): x (n, dim) float64 positions; the P pairs
 * in range ia, ib (P,) int64 and their distances dist (P,) float64, as sensing._close_pairs
 * gives them; out (n, n) uint8 (numpy bool, zeroed), where 1 is written for "i sees j".
 * Per viewer: u = (X_j - X_i) / d (u = 0 at d = 0), s = min(r / d, 1) = sin h, c = sqrt(1 - s^2),
 * the same float operations as the numpy path; k (strictly nearer: equal distances never hide)
 * hides j when u_k . u_j + s_k s_j - c_k c_j > 0, summed in that order. numpy's matmul (BLAS)
 * may sum those four terms in another order, so the two paths can differ on a cone exactly
 * tangent to another; each is deterministic. The GIL is released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* ---- the whole of visible() after the pairs in range: per viewer, its candidates sorted by
 * distance, then the same (u, s, c) and the same test as above. */

typedef struct { double d; int64_t col; } cand_t;

static void sort_cands(cand_t *a, Py_ssize_t m, cand_t *tmp, Py_ssize_t *count) {
    /* By distance: a counting sort into m buckets of equal width, then insertion (each element
     * moves only within its bucket). Branch-light: a comparison sort of ~190 random keys costs
     * ~5 ns per comparison in mispredictions here. Order among equal distances does not matter
     * (equal distances never hide). */
    if (m < 2) return;
    double top = 0.0;
    for (Py_ssize_t i = 0; i < m; i++) if (a[i].d > top) top = a[i].d;
    const double scale = top > 0.0 ? (double)(m - 1) / top : 0.0;
    memset(count, 0, (size_t)(m + 1) * sizeof(Py_ssize_t));
    for (Py_ssize_t i = 0; i < m; i++) {
        Py_ssize_t b = (Py_ssize_t)(a[i].d * scale);
        count[(b < 0 ? 0 : b >= m ? m - 1 : b) + 1]++;
    }
    for (Py_ssize_t b = 0; b < m; b++) count[b + 1] += count[b];
    for (Py_ssize_t i = 0; i < m; i++) {
        Py_ssize_t b = (Py_ssize_t)(a[i].d * scale);
        tmp[count[b < 0 ? 0 : b >= m ? m - 1 : b]++] = a[i];
    }
    for (Py_ssize_t i = 0; i < m; i++) {
        cand_t t = tmp[i];
        Py_ssize_t j = i;
        while (j > 0 && t.d < a[j - 1].d) { a[j] = a[j - 1]; j--; }
        a[j] = t;
    }
}

static int visible_rows(const double *x, const int64_t *ia, const int64_t *ib, const double *dist,
                        unsigned char *out, Py_ssize_t n, Py_ssize_t dim, Py_ssize_t P, double r) {
    const Py_ssize_t D = dim + 2;
    Py_ssize_t *start = calloc((size_t)n + 1, sizeof(Py_ssize_t));
    cand_t *cands = malloc((size_t)(2 * P + 1) * sizeof(cand_t));
    Py_ssize_t kmax = 0;
    for (Py_ssize_t p = 0; p < P; p++) { start[ia[p] + 1]++; start[ib[p] + 1]++; }
    for (Py_ssize_t v = 0; v < n; v++) {
        if (start[v + 1] > kmax) kmax = start[v + 1];
        start[v + 1] += start[v];
    }
    double *w = malloc((size_t)(kmax * D + 1) * sizeof(double));
    int64_t *first = malloc((size_t)(kmax + 1) * sizeof(int64_t));
    Py_ssize_t *fill = malloc(((size_t)n + 1) * sizeof(Py_ssize_t));
    cand_t *tmp = malloc((size_t)(kmax + 1) * sizeof(cand_t));
    Py_ssize_t *count = malloc((size_t)(kmax + 2) * sizeof(Py_ssize_t));
    if (!start || !cands || !w || !first || !fill || !tmp || !count) {
        free(start); free(cands); free(w); free(first); free(fill); free(tmp); free(count);
        return -1;
    }
    memcpy(fill, start, (size_t)n * sizeof(Py_ssize_t));
    for (Py_ssize_t p = 0; p < P; p++) {
        cands[fill[ia[p]]++] = (cand_t){dist[p], ib[p]};
        cands[fill[ib[p]]++] = (cand_t){dist[p], ia[p]};
    }
    for (Py_ssize_t v = 0; v < n; v++) {
        cand_t *c = cands + start[v];
        const Py_ssize_t m = start[v + 1] - start[v];
        sort_cands(c, m, tmp, count);
        const double *xv = x + v * dim;
        for (Py_ssize_t j = 0; j < m; j++) {
            /* as sensing.py: u = (X_j - X_i) / d (d = 0: u = 0), s = min(r / d, 1), c = sqrt(1 - s^2) */
            const double d = c[j].d;
            const double du = d > 0.0 ? d : 1.0;
            const double *xj = x + c[j].col * dim;
            double *wj = w + j * D;
            for (Py_ssize_t a = 0; a < dim; a++) wj[a] = (xj[a] - xv[a]) / du;
            const double sj = d > 0.0 ? (r / d < 1.0 ? r / d : 1.0) : 1.0;
            wj[dim] = sj;
            wj[dim + 1] = sqrt(1.0 - sj * sj);
            first[j] = (j > 0 && d == c[j - 1].d) ? first[j - 1] : j;
        }
        unsigned char hid;
        for (Py_ssize_t j = 0; j < m; j++) {
            const double *wj = w + j * D;
            hid = 0;
            if (D == 4) {
                const double a0 = wj[0], a1 = wj[1], a2 = wj[2], a3 = wj[3];
                for (int64_t k = 0; k < first[j]; k++) {
                    const double *wk = w + k * 4;
                    double dot = wk[0] * a0;
                    dot += wk[1] * a1;
                    dot += wk[2] * a2;
                    dot += (-wk[3]) * a3;
                    if (dot > 0.0) { hid = 1; break; }
                }
            } else {
                for (int64_t k = 0; k < first[j] && !hid; k++) {
                    const double *wk = w + k * D;
                    double dot = 0.0;
                    for (Py_ssize_t a = 0; a < D - 1; a++) dot += wk[a] * wj[a];
                    dot += (-wk[D - 1]) * wj[D - 1];
                    hid = dot > 0.0;
                }
            }
            if (!hid) out[v * n + c[j].col] = 1;
        }
    }
    free(start); free(cands); free(w); free(first); free(fill); free(tmp); free(count);
    return 0;
}

static PyObject *cone_visible(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer x, ia, ib, dist, out;
    Py_ssize_t n, dim, P;
    double r;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*nnnd", &x, &ia, &ib, &dist, &out, &n, &dim, &P, &r))
        return NULL;
    PyObject *result = NULL;
    int ok = n >= 0 && dim >= 2 && P >= 0 && x.len == n * dim * (Py_ssize_t)sizeof(double)
             && ia.len == P * (Py_ssize_t)sizeof(int64_t) && ib.len == ia.len
             && dist.len == P * (Py_ssize_t)sizeof(double) && out.len == n * n;
    if (ok) {
        const int64_t *a = (const int64_t *)ia.buf, *b = (const int64_t *)ib.buf;
        for (Py_ssize_t p = 0; p < P && ok; p++)
            ok = a[p] >= 0 && a[p] < n && b[p] >= 0 && b[p] < n && a[p] != b[p];
    }
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "cone_visible: buffers do not match (n, dim, P) or a pair is out of range");
    } else {
        int failed;
        Py_BEGIN_ALLOW_THREADS
        failed = visible_rows((const double *)x.buf, (const int64_t *)ia.buf, (const int64_t *)ib.buf,
                              (const double *)dist.buf, (unsigned char *)out.buf, n, dim, P, r);
        Py_END_ALLOW_THREADS
        if (failed) PyErr_NoMemory();
        else { result = Py_None; Py_INCREF(result); }
    }
    PyBuffer_Release(&x); PyBuffer_Release(&ia); PyBuffer_Release(&ib);
    PyBuffer_Release(&dist); PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"cone_visible", cone_visible, METH_VARARGS,
     "cone_visible(x, ia, ib, dist, out, n, dim, P, r): out[i, j] = 1 where i sees j"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_cone", NULL, -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__cone(void) { return PyModule_Create(&module); }
