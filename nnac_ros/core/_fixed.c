/* The kernels of nnac_ros.core.numerics in C, with the same operations in the same
 * order as its numpy code, so both give the same bits.
 *
 * Built with -ffp-contract=off (no fused multiply-add: every + and * rounds once, as
 * numpy's ufuncs do) and without -ffast-math (no reassociation).  On x86-64 doubles
 * are SSE2 (no x87 excess precision); on aarch64 IEEE double likewise.  No libm call.
 *
 *   tanh(table, s, out)   out = tanh(s): numerics.Tanh's table and Estrin's order
 *   vecmat(z, V, out)     out_j = (z_0 V_0j + z_1 V_1j) + ...  (numerics.VecMat)
 *   vdot(a, b) -> float   (a_0 b_0 + a_1 b_1) + ...            (numerics.vdot)
 *
 * Every argument is a C-contiguous float64 buffer; shapes are checked.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

#if defined(__FAST_MATH__)
#error "nnac_ros.core._fixed must not be built with -ffast-math"
#endif

#define H 64.0
#define J 1280
#define K 8
#define Q_LIMIT (64.0 * (J + 10))
#define MAGIC 6755399441055744.0   /* 1.5 2^52 */

static int get(PyObject *o, Py_buffer *v, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, v, flags) < 0)
        return -1;
    if (v->itemsize != 8 || v->format == NULL || strcmp(v->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected a contiguous float64 array", name);
        PyBuffer_Release(v);
        return -1;
    }
    return 0;
}

static PyObject *fixed_tanh(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer tb, sb, ob;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "tanh(table, s, out)");
        return NULL;
    }
    if (get(args[0], &tb, 0, "table") < 0)
        return NULL;
    if (get(args[1], &sb, 0, "s") < 0) {
        PyBuffer_Release(&tb);
        return NULL;
    }
    if (get(args[2], &ob, 1, "out") < 0) {
        PyBuffer_Release(&tb);
        PyBuffer_Release(&sb);
        return NULL;
    }
    Py_ssize_t m = sb.len / 8, cols = 2 * J + 1;
    if (tb.len != (Py_ssize_t)8 * K * cols || ob.len != sb.len) {
        PyErr_SetString(PyExc_ValueError, "tanh: table of shape (8, 2561) and out of s's length expected");
        PyBuffer_Release(&tb);
        PyBuffer_Release(&sb);
        PyBuffer_Release(&ob);
        return NULL;
    }
    const double *t = (const double *)tb.buf, *s = (const double *)sb.buf;
    double *out = (double *)ob.buf;
    int64_t magic_bits;
    const double magic = MAGIC;
    memcpy(&magic_bits, &magic, 8);
    for (Py_ssize_t i = 0; i < m; i++) {
        double q = s[i] * H;
        if (q > Q_LIMIT)           /* NaN compares false and stays NaN */
            q = Q_LIMIT;
        if (q < -Q_LIMIT)
            q = -Q_LIMIT;
        double rr = q + MAGIC;           /* round(q) + 1.5 2^52 */
        int64_t bits;
        memcpy(&bits, &rr, 8);
        int64_t idx = bits - (magic_bits - J);
        if (idx < 0)
            idx = 0;
        if (idx > 2 * J)
            idx = 2 * J;
        double j = rr - MAGIC;
        double u = q - j;
        const double *b = t + idx;
        double c0 = b[0], c1 = b[cols], c2 = b[2 * cols], c3 = b[3 * cols];
        double c4 = b[4 * cols], c5 = b[5 * cols], c6 = b[6 * cols], c7 = b[7 * cols];
        double e0 = c0 + c1 * u, e1 = c2 + c3 * u, e2 = c4 + c5 * u, e3 = c6 + c7 * u;
        double u2 = u * u;
        double f0 = e0 + e1 * u2, f1 = e2 + e3 * u2;
        double u4 = u2 * u2;
        out[i] = f0 + f1 * u4;
    }
    PyBuffer_Release(&tb);
    PyBuffer_Release(&sb);
    PyBuffer_Release(&ob);
    Py_RETURN_NONE;
}

static PyObject *fixed_vecmat(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer zb, vb, ob;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "vecmat(z, V, out)");
        return NULL;
    }
    if (get(args[0], &zb, 0, "z") < 0)
        return NULL;
    if (get(args[1], &vb, 0, "V") < 0) {
        PyBuffer_Release(&zb);
        return NULL;
    }
    if (get(args[2], &ob, 1, "out") < 0) {
        PyBuffer_Release(&zb);
        PyBuffer_Release(&vb);
        return NULL;
    }
    Py_ssize_t n = zb.len / 8, m = ob.len / 8;
    if (n < 1 || vb.len != (Py_ssize_t)8 * n * m) {
        PyErr_SetString(PyExc_ValueError, "vecmat: V of shape (len(z), len(out)) expected");
        PyBuffer_Release(&zb);
        PyBuffer_Release(&vb);
        PyBuffer_Release(&ob);
        return NULL;
    }
    const double *z = (const double *)zb.buf, *V = (const double *)vb.buf;
    double *out = (double *)ob.buf;
    for (Py_ssize_t j = 0; j < m; j++)
        out[j] = z[0] * V[j];
    for (Py_ssize_t i = 1; i < n; i++) {
        const double zi = z[i], *row = V + i * m;
        for (Py_ssize_t j = 0; j < m; j++)
            out[j] = out[j] + zi * row[j];
    }
    PyBuffer_Release(&zb);
    PyBuffer_Release(&vb);
    PyBuffer_Release(&ob);
    Py_RETURN_NONE;
}

static PyObject *fixed_vdot(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer ab, bb;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "vdot(a, b)");
        return NULL;
    }
    if (get(args[0], &ab, 0, "a") < 0)
        return NULL;
    if (get(args[1], &bb, 0, "b") < 0) {
        PyBuffer_Release(&ab);
        return NULL;
    }
    Py_ssize_t n = ab.len / 8;
    if (n < 1 || bb.len != ab.len) {
        PyErr_SetString(PyExc_ValueError, "vdot: two arrays of one length >= 1 expected");
        PyBuffer_Release(&ab);
        PyBuffer_Release(&bb);
        return NULL;
    }
    const double *a = (const double *)ab.buf, *b = (const double *)bb.buf;
    double acc = a[0] * b[0];
    for (Py_ssize_t i = 1; i < n; i++)
        acc = acc + a[i] * b[i];
    PyBuffer_Release(&ab);
    PyBuffer_Release(&bb);
    return PyFloat_FromDouble(acc);
}

static PyMethodDef methods[] = {
    {"tanh", (PyCFunction)(void (*)(void))fixed_tanh, METH_FASTCALL, "out = tanh(s) (numerics.Tanh)"},
    {"vecmat", (PyCFunction)(void (*)(void))fixed_vecmat, METH_FASTCALL, "out = z^T V, rows in order"},
    {"vdot", (PyCFunction)(void (*)(void))fixed_vdot, METH_FASTCALL, "a . b, left to right"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fixed", "Fixed-order kernels of nnac_ros.core.numerics.", -1, methods,
};

PyMODINIT_FUNC PyInit__fixed(void)
{
    return PyModule_Create(&module);
}
