/* The kernels of nnac_ros.core.numerics in C, with the same operations in the same
 * order as its numpy code, so both give the same bits.
 *
 * Built with -ffp-contract=off (no fused multiply-add: every + and * rounds once, as
 * numpy's ufuncs do) and without -ffast-math (no reassociation).  On x86-64 doubles
 * are SSE2 (no x87 excess precision); on aarch64 IEEE double likewise.  No libm call.
 *
 *   tanh(table, s, out)   out = tanh(s): numerics.Tanh's table and Estrin's order
 *   tanh1(table, x)       the same for one float (numerics.tanh)
 *   sin(x)                numerics.sin (|x| >= 2^19 pi/2: the Python function given to
 *                         set_sin_fallback, which reduces exactly in rationals)
 *   vecmat(z, V, out)     out_j = (z_0 V_0j + z_1 V_1j) + ...  (numerics.VecMat)
 *   vdot(a, b) -> float   (a_0 b_0 + a_1 b_1) + ...            (numerics.vdot)
 *   outer(a, b, out)      out_ij = a_i b_j                     (numerics.outer)
 *   axpy2(k, a, x, t, out_t, out_x)   out_t = t + k x, out_x = a x  (numerics.axpy2)
 *
 * Every argument is a C-contiguous float64 buffer; shapes are checked.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <math.h>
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

static void release(Py_buffer *v, int n)
{
    for (int i = 0; i < n; i++)
        PyBuffer_Release(&v[i]);
}

/* The buffers of args[first .. first + n - 1] into v (names[i] in messages; those from
 * index `writable` on must be writable): all of them, or none and -1 with the error set,
 * also for a wrong number of arguments (`usage` names the call). */
static int get_all(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t first, Py_buffer *v, int n,
                   const char *const *names, int writable, const char *usage)
{
    if (nargs != first + n) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    for (int i = 0; i < n; i++) {
        if (get(args[first + i], &v[i], i >= writable, names[i]) < 0) {
            release(v, i);
            return -1;
        }
    }
    return 0;
}

/* Release the buffers; None, or NULL where an error was set meanwhile. */
static PyObject *done(Py_buffer *v, int n)
{
    release(v, n);
    if (PyErr_Occurred())
        return NULL;
    Py_RETURN_NONE;
}

static double tanh_one(const double *t, double x)
{
    const Py_ssize_t cols = 2 * J + 1;
    int64_t magic_bits;
    const double magic = MAGIC;
    memcpy(&magic_bits, &magic, 8);
    double q = x * H;
    if (q > Q_LIMIT)           /* NaN compares false and stays NaN */
        q = Q_LIMIT;
    if (q < -Q_LIMIT)
        q = -Q_LIMIT;
    double rr = q + MAGIC;     /* round(q) + 1.5 2^52 */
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
    return f0 + f1 * u4;
}

static PyObject *fixed_tanh(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"table", "s", "out"};
    Py_buffer v[3];
    if (get_all(args, nargs, 0, v, 3, names, 2, "tanh(table, s, out)") < 0)
        return NULL;
    Py_ssize_t m = v[1].len / 8;
    if (v[0].len != (Py_ssize_t)8 * K * (2 * J + 1) || v[2].len != v[1].len) {
        PyErr_SetString(PyExc_ValueError, "tanh: table of shape (8, 2561) and out of s's length expected");
    } else {
        const double *t = (const double *)v[0].buf, *s = (const double *)v[1].buf;
        double *out = (double *)v[2].buf;
        for (Py_ssize_t i = 0; i < m; i++)
            out[i] = tanh_one(t, s[i]);
    }
    return done(v, 3);
}

static PyObject *fixed_vecmat(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"z", "V", "out"};
    Py_buffer v[3];
    if (get_all(args, nargs, 0, v, 3, names, 2, "vecmat(z, V, out)") < 0)
        return NULL;
    Py_ssize_t n = v[0].len / 8, m = v[2].len / 8;
    if (n < 1 || v[1].len != (Py_ssize_t)8 * n * m) {
        PyErr_SetString(PyExc_ValueError, "vecmat: V of shape (len(z), len(out)) expected");
    } else {
        const double *z = (const double *)v[0].buf, *V = (const double *)v[1].buf;
        double *out = (double *)v[2].buf;
        for (Py_ssize_t j = 0; j < m; j++)
            out[j] = z[0] * V[j];
        for (Py_ssize_t i = 1; i < n; i++) {
            const double zi = z[i], *row = V + i * m;
            for (Py_ssize_t j = 0; j < m; j++)
                out[j] = out[j] + zi * row[j];
        }
    }
    return done(v, 3);
}

static PyObject *fixed_vdot(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"a", "b"};
    Py_buffer v[2];
    if (get_all(args, nargs, 0, v, 2, names, 2, "vdot(a, b)") < 0)
        return NULL;
    Py_ssize_t n = v[0].len / 8;
    double acc = 0.0;
    if (n < 1 || v[1].len != v[0].len) {
        PyErr_SetString(PyExc_ValueError, "vdot: two arrays of one length >= 1 expected");
    } else {
        const double *a = (const double *)v[0].buf, *b = (const double *)v[1].buf;
        acc = a[0] * b[0];
        for (Py_ssize_t i = 1; i < n; i++)
            acc = acc + a[i] * b[i];
    }
    release(v, 2);
    return PyErr_Occurred() ? NULL : PyFloat_FromDouble(acc);
}

static PyObject *fixed_tanh1(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer tb;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "tanh1(table, x)");
        return NULL;
    }
    double x = PyFloat_AsDouble(args[1]);
    if (x == -1.0 && PyErr_Occurred())
        return NULL;
    if (get(args[0], &tb, 0, "table") < 0)
        return NULL;
    if (tb.len != (Py_ssize_t)8 * K * (2 * J + 1)) {
        PyErr_SetString(PyExc_ValueError, "tanh1: table of shape (8, 2561) expected");
        PyBuffer_Release(&tb);
        return NULL;
    }
    double y = tanh_one((const double *)tb.buf, x);
    PyBuffer_Release(&tb);
    return PyFloat_FromDouble(y);
}

/* fdlibm's k_sin.c, k_cos.c (Sun Microsystems 1993, freely distributable) */
static const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                    S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                    S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
static const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                    C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                    C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
static const double INV_PIO2 = 0x1.45f306dc9c883p-1;
static const double P1 = 0x1.921fb544p+0, P1T = 0x1.0b4611a626331p-34;
static const double P2 = 0x1.0b4611a6p-34, P2T = 0x1.3198a2e037073p-69;
static const double P3 = 0x1.3198a2ep-69, P3T = 0x1.b839a252049c1p-104;
#define REDUCE_LIMIT 823549.6

static double ksin(double x, double y)
{
    double z = x * x, v = z * x;
    double r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

static double kcos(double x, double y)
{
    double z = x * x, w = z * z;
    double r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    double hz = 0.5 * z;
    w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + (z * r - x * y));
}

static int exponent(double x)
{
    int e;
    if (x == 0.0)
        return 0;
    frexp(x, &e);      /* exact: not a rounding libm function */
    return e;
}

static PyObject *sin_fallback = NULL;

static PyObject *fixed_set_sin_fallback(PyObject *self, PyObject *f)
{
    Py_XINCREF(f);
    Py_XSETREF(sin_fallback, f);
    Py_RETURN_NONE;
}

static PyObject *fixed_sin(PyObject *self, PyObject *arg)
{
    double x = PyFloat_AsDouble(arg);
    if (x == -1.0 && PyErr_Occurred())
        return NULL;
    double ax = x < 0 ? -x : x;
    if (ax < 0.7853981633974483) {
        if (ax < 7.450580596923828e-09)
            return PyFloat_FromDouble(x);
        double z = x * x;
        return PyFloat_FromDouble(x + (z * x) * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6))))));
    }
    if (x != x)
        return PyFloat_FromDouble(x);
    if (!(ax < REDUCE_LIMIT)) {     /* +-inf too: the Python code raises as math.sin does */
        if (sin_fallback == NULL) {
            PyErr_SetString(PyExc_ValueError, "sin: no fallback for |x| >= 2^19 pi/2");
            return NULL;
        }
        return PyObject_CallOneArg(sin_fallback, arg);
    }
    double fn = nearbyint(x * INV_PIO2);   /* rounding mode: to nearest, ties to even */
    double r = x - fn * P1, w = fn * P1T, y0 = r - w, t;
    int ex = exponent(x);
    if (ex - exponent(y0) > 16) {
        t = r;
        w = fn * P2;
        r = t - w;
        w = fn * P2T - ((t - r) - w);
        y0 = r - w;
        if (ex - exponent(y0) > 49) {
            t = r;
            w = fn * P3;
            r = t - w;
            w = fn * P3T - ((t - r) - w);
            y0 = r - w;
        }
    }
    double y1 = (r - y0) - w;
    long n = (long)fn & 3;
    double v = n == 0 ? ksin(y0, y1) : n == 1 ? kcos(y0, y1) : n == 2 ? -ksin(y0, y1) : -kcos(y0, y1);
    return PyFloat_FromDouble(v);
}

static PyObject *fixed_outer(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"a", "b", "out"};
    Py_buffer v[3];
    if (get_all(args, nargs, 0, v, 3, names, 2, "outer(a, b, out)") < 0)
        return NULL;
    Py_ssize_t n = v[0].len / 8, m = v[1].len / 8;
    if (v[2].len != (Py_ssize_t)8 * n * m) {
        PyErr_SetString(PyExc_ValueError, "outer: out of shape (len(a), len(b)) expected");
    } else {
        const double *a = (const double *)v[0].buf, *b = (const double *)v[1].buf;
        double *out = (double *)v[2].buf;
        for (Py_ssize_t i = 0; i < n; i++)
            for (Py_ssize_t j = 0; j < m; j++)
                out[i * m + j] = a[i] * b[j];
    }
    return done(v, 3);
}

static PyObject *fixed_axpy2(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"x", "t", "out_t", "out_x"};
    const char *usage = "axpy2(k, a, x, t, out_t, out_x)";
    Py_buffer v[4];
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, usage);
        return NULL;
    }
    double k = PyFloat_AsDouble(args[0]), a = PyFloat_AsDouble(args[1]);
    if (PyErr_Occurred() || get_all(args, nargs, 2, v, 4, names, 2, usage) < 0)
        return NULL;
    Py_ssize_t n = v[0].len / 8;
    if (v[1].len != v[0].len || v[2].len != v[0].len || v[3].len != v[0].len) {
        PyErr_SetString(PyExc_ValueError, "axpy2: four arrays of one size expected");
    } else {
        const double *x = (const double *)v[0].buf, *t = (const double *)v[1].buf;
        double *ot = (double *)v[2].buf, *ox = (double *)v[3].buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            double xi = x[i];
            ot[i] = k * xi + t[i];
            ox[i] = a * xi;
        }
    }
    return done(v, 4);
}

static PyMethodDef methods[] = {
    {"tanh", (PyCFunction)(void (*)(void))fixed_tanh, METH_FASTCALL, "out = tanh(s) (numerics.Tanh)"},
    {"vecmat", (PyCFunction)(void (*)(void))fixed_vecmat, METH_FASTCALL, "out = z^T V, rows in order"},
    {"vdot", (PyCFunction)(void (*)(void))fixed_vdot, METH_FASTCALL, "a . b, left to right"},
    {"tanh1", (PyCFunction)(void (*)(void))fixed_tanh1, METH_FASTCALL, "tanh of one float (numerics.tanh)"},
    {"sin", (PyCFunction)fixed_sin, METH_O, "sin of one float (numerics.sin)"},
    {"set_sin_fallback", (PyCFunction)fixed_set_sin_fallback, METH_O, "the sin for |x| >= 2^19 pi/2"},
    {"outer", (PyCFunction)(void (*)(void))fixed_outer, METH_FASTCALL, "out_ij = a_i b_j"},
    {"axpy2", (PyCFunction)(void (*)(void))fixed_axpy2, METH_FASTCALL, "out_t = t + k x, out_x = a x"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fixed", "Fixed-order kernels of nnac_ros.core.numerics.", -1, methods,
};

PyMODINIT_FUNC PyInit__fixed(void)
{
    return PyModule_Create(&module);
}
