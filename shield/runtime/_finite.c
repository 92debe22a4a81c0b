/*
 * The shield's test of a state for NaN and inf, compiled: the same test as
 * shield.runtime.core.all_finite's numpy path (the sum of the squares is finite, so entries
 * beyond about 1e154 count as not finite), in one call without numpy's dot product (whose BLAS
 * call costs several microseconds when it is out of the caches, as between two environment
 * steps).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

static const char all_finite_doc[] =
    "all_finite(values) -> bool | None\n\n"
    "Whether the sum of the squares of a C-contiguous float64 buffer's entries is finite;\n"
    "None for anything else (the caller's numpy path then decides).";

static PyObject *all_finite(PyObject *Py_UNUSED(self), PyObject *given) {
    Py_buffer view;
    if (PyObject_GetBuffer(given, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    if (view.itemsize != sizeof(double) || view.format == NULL || strcmp(view.format, "d") != 0) {
        PyBuffer_Release(&view);
        Py_RETURN_NONE;
    }
    const double *x = view.buf;
    Py_ssize_t n = view.len / (Py_ssize_t)sizeof(double);
    double total = 0.0;
    for (Py_ssize_t i = 0; i < n; ++i) total += x[i] * x[i];
    PyBuffer_Release(&view);
    return PyBool_FromLong(isfinite(total));
}

static PyMethodDef methods[] = {
    {"all_finite", all_finite, METH_O, all_finite_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    .m_base = PyModuleDef_HEAD_INIT,
    .m_name = "_finite",
    .m_doc = "The shield's NaN and inf test of a state, compiled.",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__finite(void) { return PyModule_Create(&module); }
