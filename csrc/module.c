/* vibrissa._core: the closed loop's batch integrator and a built-in stiff test problem.
 *
 * Only the Python C API is used. Array inputs come through the buffer protocol
 * (C-contiguous float64, or int32/int64 for the adaptor codes); array outputs are
 * bytes objects of native float64 that Python wraps with numpy.frombuffer.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdarg.h>
#include <stdio.h>
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>

#include "automaton.h"
#include "hybrid.h"
#include "metrics.h"
#include "radau5.h"
#include "vib_model.h"

/* ------------------------------------------------------------------ buffers */

/* Raise exc with a printf-formatted message (doubles printed with %.17g etc.). */
static void raise_fmt(PyObject *exc, const char *fmt, ...) {
    char msg[300];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    PyErr_SetString(exc, msg);
}



typedef struct {
    Py_buffer view;
    int held;
} buf;

static void buf_release(buf *b) {
    if (b->held) PyBuffer_Release(&b->view);
    b->held = 0;
}

/* Kind of a struct-module format character (with an optional byte-order prefix). */
static char fmt_code(const Py_buffer *v) {
    const char *f = v->format ? v->format : "B";
    if (*f == '@' || *f == '=' || *f == '<' || *f == '>' || *f == '!') {
#if PY_BIG_ENDIAN
        if (*f == '<') return '?';
#else
        if (*f == '>' || *f == '!') return '?';
#endif
        ++f;
    }
    if (f[0] == 0 || f[1] != 0) return '?';
    return f[0];
}

/* Get a C-contiguous float64 buffer of ndim dimensions; shape[k] < 0 means any. */
static int get_f64(PyObject *obj, const char *name, int ndim, const Py_ssize_t *shape, buf *b,
                   const char *shape_text) {
    b->held = 0;
    if (PyObject_GetBuffer(obj, &b->view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError,
                     "%s must be a C-contiguous float64 array (buffer protocol), got %.100s",
                     name, Py_TYPE(obj)->tp_name);
        return -1;
    }
    b->held = 1;
    if (fmt_code(&b->view) != 'd' || b->view.itemsize != 8) {
        PyErr_Format(PyExc_TypeError, "%s must have dtype float64, got format '%s'", name,
                     b->view.format ? b->view.format : "B");
        buf_release(b);
        return -1;
    }
    int ok = b->view.ndim == ndim;
    for (int k = 0; ok && k < ndim; ++k)
        if (shape[k] >= 0 && b->view.shape[k] != shape[k]) ok = 0;
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s must have shape %s", name, shape_text);
        buf_release(b);
        return -1;
    }
    const double *d = b->view.buf;
    Py_ssize_t n = b->view.len / 8;
    for (Py_ssize_t i = 0; i < n; ++i)
        if (!isfinite(d[i])) {
            raise_fmt(PyExc_ValueError, "%s must be finite: element %zd (flat index) is %g", name,
                      i, d[i]);
            buf_release(b);
            return -1;
        }
    return 0;
}

static PyObject *bytes_of(const double *d, Py_ssize_t n) {
    return PyBytes_FromStringAndSize((const char *)d, n * (Py_ssize_t)sizeof(double));
}

static int check_pos(double v, const char *name) {
    if (!(v > 0.0) || !isfinite(v)) {
        raise_fmt(PyExc_ValueError, "%s must be finite and > 0, got %g", name, v);
        return -1;
    }
    return 0;
}

static int check_rtol(double rtol) {
    if (!(rtol >= 10.0 * DBL_EPSILON && rtol < 1.0) || !isfinite(rtol)) {
        raise_fmt(PyExc_ValueError, "rtol must lie in [%g, 1), got %g", 10.0 * DBL_EPSILON, rtol);
        return -1;
    }
    return 0;
}

/* t_eval: None, or float64 1-D, non-decreasing, inside [lo, hi]. */
static int get_t_eval(PyObject *obj, double lo, double hi, buf *b) {
    Py_ssize_t any = -1;
    if (get_f64(obj, "t_eval", 1, &any, b, "(n,)")) return -1;
    const double *t = b->view.buf;
    Py_ssize_t n = b->view.shape[0];
    for (Py_ssize_t i = 0; i < n; ++i) {
        if (t[i] < lo || t[i] > hi) {
            raise_fmt(PyExc_ValueError, "t_eval must lie in [%.17g, %.17g]: t_eval[%zd] = %.17g",
                      lo, hi, i, t[i]);
            buf_release(b);
            return -1;
        }
        if (i > 0 && t[i] < t[i - 1]) {
            PyErr_Format(PyExc_ValueError, "t_eval must be sorted (non-decreasing): t_eval[%zd] < t_eval[%zd]",
                         i, i - 1);
            buf_release(b);
            return -1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ recording observer */

typedef struct {
    /* step mode: growable; t_eval mode: n_eval rows preset to NaN */
    int step_mode;
    const double *t_eval;
    long n_eval, next;
    double *t, *x, *y;
    long n, cap;
    int out_error;
} recorder;

static int rec_grow(recorder *r) {
    long cap = r->cap ? 2 * r->cap : 256;
    double *t = realloc(r->t, sizeof(double) * cap);
    if (!t) return 1;
    r->t = t;
    double *x = realloc(r->x, sizeof(double) * VIB_NX * cap);
    if (!x) return 1;
    r->x = x;
    double *y = realloc(r->y, sizeof(double) * VIB_NOUT * cap);
    if (!y) return 1;
    r->y = y;
    r->cap = cap;
    return 0;
}

/* One row: the state and its outputs (from the run's cached time signals). */
static int rec_point(recorder *r, const hyb_view *v, long row, int mode, double t, const double *x) {
    memcpy(r->x + VIB_NX * row, x, sizeof(double) * VIB_NX);
    if (hyb_outputs(v, mode, t, x, r->y + VIB_NOUT * row) != 0) {
        r->out_error = 1;
        return 1;
    }
    return 0;
}

static int rec_observer(void *ctx, const hyb_view *v) {
    recorder *r = ctx;
    /* an event point is recorded with the mode after the switch (right limit); a further
     * switch at the same time (a zero-length substep) records it again, so that the point
     * carries the mode after the last switch there */
    const int again = v->kind == HYB_OBS_STEP && v->t1 == v->t0 && v->new_mode != v->mode;
    if (r->step_mode) {
        if (v->kind == HYB_OBS_STEP && r->n > 0 && v->t1 <= r->t[r->n - 1])
            return again && v->t1 == r->t[r->n - 1] ? rec_point(r, v, r->n - 1, v->new_mode, v->t1, v->x1) : 0;
        if (r->n == r->cap && rec_grow(r)) return -1;
        r->t[r->n] = v->t1;
        if (rec_point(r, v, r->n, v->new_mode, v->t1, v->x1)) return 1;
        r->n++;
        return 0;
    }
    for (long j = r->next - 1; again && j >= 0 && r->t_eval[j] == v->t1; --j)
        if (rec_point(r, v, j, v->new_mode, v->t1, v->x1)) return 1;
    double x[VIB_NX];
    while (r->next < r->n_eval && r->t_eval[r->next] <= v->t1) {
        double t = r->t_eval[r->next];
        hyb_dense(v, t, x);
        if (rec_point(r, v, r->next, t == v->t1 ? v->new_mode : v->mode, t, x)) return 1;
        r->next++;
    }
    return 0;
}

/* ------------------------------------------------------------------ batch */

typedef struct {
    hyb_result res;
    recorder rec;
    met_acc met;                  /* used when the batch asks for metrics */
    double metrics[VIB_NMET];
} point_out;

/* Observer of a metrics run: record (t_eval points, if any) and accumulate. */
static int rec_met_observer(void *ctx, const hyb_view *v) {
    point_out *o = ctx;
    int rc = rec_observer(&o->rec, v);
    if (rc) return rc;
    return met_observe(&o->met, v);
}

typedef struct {
    const double *params, *x0;
    const void *adaptors;
    int adaptor_size;   /* 4 or 8 bytes */
    const double *t_end; /* per point */
    const double *t_eval;
    long n_eval;        /* -1: step points */
    int with_metrics;   /* accumulate the run metrics (metrics.h) */
    double transient;   /* their T_tr, s */
    hyb_config cfg;
    Py_ssize_t n_points;
    point_out *out;
    Py_ssize_t next;
    pthread_mutex_t lock;
} batch;

/* The cancel flag a SIGINT sets while simulate_batch(sigint=True) runs (main thread only). */
static volatile int *sigint_cancel = NULL;

static void on_sigint(int sig) {
    (void)sig;
    if (sigint_cancel) *sigint_cancel = 1;
}

static int adaptor_at(const batch *b, Py_ssize_t i) {
    if (b->adaptor_size == 4) return ((const int *)b->adaptors)[i];
    long long v = ((const long long *)b->adaptors)[i];
    return (v < 0 || v > 1000) ? -1 : (int)v;
}

static void run_point(batch *b, Py_ssize_t i) {
    point_out *o = &b->out[i];
    memset(o, 0, sizeof *o);
    recorder *r = &o->rec;
    if (b->n_eval < 0) {
        r->step_mode = 1;
    } else {
        r->t_eval = b->t_eval;
        r->n_eval = b->n_eval;
        if (b->n_eval > 0) {
            r->x = malloc(sizeof(double) * VIB_NX * b->n_eval);
            r->y = malloc(sizeof(double) * VIB_NOUT * b->n_eval);
            if (!r->x || !r->y) {
                o->res.status = HYB_NO_MEMORY;
                snprintf(o->res.message, sizeof o->res.message, "out of memory for t_eval output");
                return;
            }
            for (long k = 0; k < VIB_NX * b->n_eval; ++k) r->x[k] = NAN;
            for (long k = 0; k < VIB_NOUT * b->n_eval; ++k) r->y[k] = NAN;
        }
    }
    const double *p = b->params + (size_t)i * VIB_NP;
    if (b->with_metrics) {
        met_init(&o->met, p, b->t_end[i], b->transient);
        hyb_run(&b->cfg, p, adaptor_at(b, i), b->x0 + (size_t)i * VIB_NX, b->t_end[i],
                rec_met_observer, o, &o->res);
        met_finish(&o->met, &o->res, o->metrics);
    } else {
        hyb_run(&b->cfg, p, adaptor_at(b, i), b->x0 + (size_t)i * VIB_NX, b->t_end[i],
                rec_observer, r, &o->res);
    }
    if (r->out_error && o->res.status == HYB_OBSERVER_STOP) {
        o->res.status = HYB_MODEL_ERROR;
        snprintf(o->res.message, sizeof o->res.message,
                 "generated output function failed at t = %.17g", o->res.t);
    }
}

static void *worker(void *arg) {
    batch *b = arg;
    for (;;) {
        pthread_mutex_lock(&b->lock);
        Py_ssize_t i = b->next++;
        pthread_mutex_unlock(&b->lock);
        if (i >= b->n_points) break;
        run_point(b, i);
    }
    return NULL;
}

static int dict_set(PyObject *d, const char *key, PyObject *v) {
    if (!v) return -1;
    int rc = PyDict_SetItemString(d, key, v);
    Py_DECREF(v);
    return rc;
}

static PyObject *point_dict(const point_out *o, long n_eval, int with_metrics) {
    const hyb_result *r = &o->res;
    PyObject *d = PyDict_New();
    if (!d) return NULL;
    PyObject *stats = PyDict_New();
    if (!stats) { Py_DECREF(d); return NULL; }
    long events = 0;
    for (int e = 1; e <= VIB_NEVENTS; ++e) events += r->n_event[e];
    struct { const char *k; long v; } items[] = {
        {"accepted", r->st.accepted}, {"rejected", r->st.rejected}, {"nfev", r->st.nfev},
        {"njev", r->st.njev}, {"nlu", r->st.nlu}, {"newton_failures", r->st.newton_fail},
        {"step_attempts", r->st.steps}, {"full_newton", r->st.full_newton},
        {"floor_steps", r->st.floor_steps}, {"events", events},
    };
    for (size_t k = 0; k < sizeof items / sizeof items[0]; ++k)
        if (dict_set(stats, items[k].k, PyLong_FromLong(items[k].v))) goto fail_stats;
    for (int e = 1; e <= VIB_NEVENTS; ++e)
        if (dict_set(stats, VIB_EVENT_RECORDS[e], PyLong_FromLong(r->n_event[e]))) goto fail_stats;
    for (int c = 0; c < HYB_NCOUNTERS; ++c)
        if (dict_set(stats, HYB_COUNTER_NAMES[c], PyLong_FromLong(r->counter[c]))) goto fail_stats;
    if (dict_set(d, "stats", stats)) { Py_DECREF(d); return NULL; }
    if (dict_set(d, "status", PyLong_FromLong(r->status))) goto fail;
    if (dict_set(d, "status_name", PyUnicode_FromString(hyb_status_name(r->status)))) goto fail;
    if (dict_set(d, "message", PyUnicode_FromString(r->message))) goto fail;
    if (dict_set(d, "t_stop", PyFloat_FromDouble(r->t))) goto fail;
    if (dict_set(d, "x_stop", bytes_of(r->x, VIB_NX))) goto fail;
    if (dict_set(d, "mode_stop", PyLong_FromLong(r->mode))) goto fail;
    for (int e = 1; e <= VIB_NEVENTS; ++e)
        if (dict_set(d, VIB_EVENT_RECORDS[e], bytes_of(r->times[e].t, r->times[e].n))) goto fail;
    if (dict_set(d, "mode_t", bytes_of(r->modes.t, r->modes.n))) goto fail;
    if (dict_set(d, "mode_seq", PyBytes_FromStringAndSize((const char *)r->modes.mode,
                                                           r->modes.n * (Py_ssize_t)sizeof(int))))
        goto fail;
    const recorder *rec = &o->rec;
    long rows = rec->step_mode ? rec->n : n_eval;
    if (rec->step_mode) {
        if (dict_set(d, "t", bytes_of(rec->t, rows))) goto fail;
    } else {
        if (PyDict_SetItemString(d, "t", Py_None)) goto fail;
    }
    if (rows > 0 && (!rec->x || !rec->y)) rows = 0;
    if (dict_set(d, "x", bytes_of(rec->x, VIB_NX * rows))) goto fail;
    if (dict_set(d, "y", bytes_of(rec->y, VIB_NOUT * rows))) goto fail;
    if (with_metrics && dict_set(d, "metrics", bytes_of(o->metrics, VIB_NMET))) goto fail;
    return d;
fail_stats:
    Py_DECREF(stats);
fail:
    Py_DECREF(d);
    return NULL;
}

PyDoc_STRVAR(simulate_batch_doc,
"simulate_batch(params, adaptors, x0, t_end, t_eval, rtol, atol, hysteresis, max_steps,\n"
"               k_max, max_events, nthreads) -> list of dict\n\n"
"Integrate N closed-loop scenarios on [0, t_end] with Radau IIA and the hybrid\n"
"automaton of docs/hybrid.md, releasing the GIL and running on nthreads threads.\n\n"
"params: float64 (N, NP); adaptors: int32 or int64 (N,), automaton codes (AUTOMATA); x0: float64\n"
"(N, NX); t_end: float64 (N,); t_eval: None for the accepted step points (with event points), or a sorted\n"
"float64 (n,) inside [0, min(t_end)] (n = 0: no trajectory). Each dict has status, status_name,\n"
"message, t_stop, x_stop (bytes), mode_stop, stats (dict), one bytes of float64 event times per\n"
"name in EVENT_RECORDS, mode_t/mode_seq (bytes of float64 / native int: the mode sequence),\n"
"t (bytes, step points only, else None), x (bytes, rows x NX), y (bytes, rows x NOUT). With\n"
"transient (s, >= 0) given, each dict has metrics (bytes of MET_COUNT float64, the observer\n"
"metrics of vibrissa.model.metrics, accumulated during the run). chart (default -1): the\n"
"coordinates every run integrates in, a code of VIB_CHARTS (-1: each automaton's own).\n"
"cancel (default None): a writable int32 array; once another thread sets cancel[0] != 0,\n"
"every run stops after its current step with status 'interrupted'. sigint (default False,\n"
"main thread only): during the call a SIGINT sets cancel[0] = 1 instead of reaching\n"
"Python's handler (restored afterwards). events_off (default 0): bit e set switches event\n"
"code e off (never watched). floors (default 1): 0 switches the charts' rate floors of the\n"
"error norm off (vibrissa.model.charts.RATE_FLOOR_OPTION). stages (required, a keyword):\n"
"Radau IIA with 3 stages (order 5) or 5 (order 9); vibrissa.options.METHODS maps the\n"
"method names to them.\n"
"Results do not depend on nthreads.");

static PyObject *simulate_batch(PyObject *self, PyObject *args, PyObject *kw) {
    static char *kwlist[] = {"params", "adaptors", "x0", "t_end", "t_eval", "rtol", "atol",
                             "hysteresis", "max_steps", "k_max", "max_events", "nthreads",
                             "transient", "chart", "cancel", "sigint", "events_off", "stages", "floors",
                             NULL};
    PyObject *o_params, *o_adapt, *o_x0, *o_teval, *o_tend;
    double rtol, atol, hyst, k_max;
    long long max_steps, max_events;
    int nthreads;
    PyObject *o_transient = Py_None, *o_cancel = Py_None;
    int chart = -1, sigint = 0, stages = 0, floors = 1; /* stages 0: not given */
    unsigned int events_off = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOOOdddLdLi|OiOpIip", kwlist, &o_params, &o_adapt, &o_x0,
                                     &o_tend, &o_teval, &rtol, &atol, &hyst, &max_steps, &k_max,
                                     &max_events, &nthreads, &o_transient, &chart, &o_cancel, &sigint,
                                     &events_off, &stages, &floors))
        return NULL;
    if (stages == 0) {
        PyErr_SetString(PyExc_TypeError, "simulate_batch() needs stages=3 or stages=5 (the method's "
                                         "Radau IIA stage count, vibrissa.options.METHODS)");
        return NULL;
    }
    if (stages != 3 && stages != 5) {
        raise_fmt(PyExc_ValueError, "stages must be 3 or 5, got %d", stages);
        return NULL;
    }
    if (chart < -1 || chart >= VIB_NCHARTS) {
        raise_fmt(PyExc_ValueError, "chart must be -1 (each automaton's own) or a code in [0, %d)", VIB_NCHARTS);
        return NULL;
    }
    /* transient None: no metrics; a number >= 0 (s): accumulate them */
    const int with_metrics = o_transient != Py_None;
    double transient = 0.0;
    if (with_metrics) {
        transient = PyFloat_AsDouble(o_transient);
        if (transient == -1.0 && PyErr_Occurred()) return NULL;
        if (!(transient >= 0.0) || !isfinite(transient)) {
            raise_fmt(PyExc_ValueError, "transient must be finite and >= 0 s, got %g", transient);
            return NULL;
        }
    }
    if (check_rtol(rtol) || check_pos(atol, "atol")) return NULL;
    if (!(hyst >= 0.0) || !isfinite(hyst)) {
        raise_fmt(PyExc_ValueError, "hysteresis must be finite and >= 0, got %g", hyst);
        return NULL;
    }
    if (max_steps < 1) { PyErr_SetString(PyExc_ValueError, "max_steps must be >= 1"); return NULL; }
    if (max_events < 0) { PyErr_SetString(PyExc_ValueError, "max_events must be >= 0"); return NULL; }
    if (!(k_max > 0.0)) {
        raise_fmt(PyExc_ValueError, "k_max must be > 0, got %g", k_max);
        return NULL;
    }
    if (nthreads < 1) { PyErr_SetString(PyExc_ValueError, "nthreads must be >= 1"); return NULL; }

    buf bp = {0}, bx = {0}, ba = {0}, bt = {0}, be = {0}, bc = {0};
    PyObject *result = NULL;
    if (o_cancel != Py_None) {  /* a writable int32 flag, read while the runs go on */
        int bad = PyObject_GetBuffer(o_cancel, &bc.view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0;
        if (bad) PyErr_Clear();
        else {
            bc.held = 1;
            bad = fmt_code(&bc.view) != 'i' || bc.view.itemsize != 4 || bc.view.len < 4;
        }
        if (bad) {
            buf_release(&bc);
            PyErr_SetString(PyExc_TypeError, "cancel must be None or a writable int32 array of length >= 1");
            return NULL;
        }
    }
    Py_ssize_t shp[2] = {-1, VIB_NP};
    if (get_f64(o_params, "params", 2, shp, &bp, "(N, NP) with NP = " Py_STRINGIFY(VIB_NP))) goto done;
    Py_ssize_t N = bp.view.shape[0];
    Py_ssize_t shx[2] = {N, VIB_NX};
    if (get_f64(o_x0, "x0", 2, shx, &bx, "(N, NX), N = len(params)")) goto done;
    if (get_f64(o_tend, "t_end", 1, &N, &be, "(N,), N = len(params)")) goto done;
    const double *tends = be.view.buf;
    double t_end_min = INFINITY;
    for (Py_ssize_t i = 0; i < N; ++i) {
        if (!(tends[i] > 0.0)) {
            raise_fmt(PyExc_ValueError, "t_end must be > 0: t_end[%zd] = %g", i, tends[i]);
            goto done;
        }
        t_end_min = fmin(t_end_min, tends[i]);
    }
    if (PyObject_GetBuffer(o_adapt, &ba.view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
        PyErr_Clear();
        PyErr_SetString(PyExc_TypeError, "adaptors must be a C-contiguous int32 or int64 array");
        goto done;
    }
    ba.held = 1;
    {
        char c = fmt_code(&ba.view);
        int isint = (c == 'i' || c == 'l' || c == 'q') &&
                    (ba.view.itemsize == 4 || ba.view.itemsize == 8);
        if (!isint) {
            PyErr_Format(PyExc_TypeError, "adaptors must have dtype int32 or int64, got format '%s'",
                         ba.view.format ? ba.view.format : "B");
            goto done;
        }
        if (ba.view.ndim != 1 || ba.view.shape[0] != N) {
            PyErr_SetString(PyExc_ValueError, "adaptors must have shape (N,), N = len(params)");
            goto done;
        }
    }
    long n_eval = -1;
    if (o_teval != Py_None) {
        if (get_t_eval(o_teval, 0.0, N > 0 ? t_end_min : INFINITY, &bt)) goto done;
        n_eval = (long)bt.view.shape[0];
    }
    batch b;
    memset(&b, 0, sizeof b);
    b.params = bp.view.buf;
    b.x0 = bx.view.buf;
    b.adaptors = ba.view.buf;
    b.adaptor_size = (int)ba.view.itemsize;
    for (Py_ssize_t i = 0; i < N; ++i) {
        int a = adaptor_at(&b, i);
        if (a < 0 || a >= VIB_NAUTOMATA) {
            PyErr_Format(PyExc_ValueError, "adaptors[%zd] must be an automaton code in [0, %d)", i,
                         VIB_NAUTOMATA);
            goto done;
        }
    }
    b.t_end = tends;
    b.t_eval = n_eval >= 0 ? bt.view.buf : NULL;
    b.n_eval = n_eval;
    b.with_metrics = with_metrics;
    b.transient = transient;
    b.cfg = (hyb_config){.rtol = rtol, .atol = atol, .hysteresis = hyst, .k_max = k_max,
                         .max_steps = (long)max_steps, .max_events = (long)max_events,
                         .h_init = 0.0, .chart = chart, .events_off = events_off, .floors = floors, .stages = stages,
                         .cancel = bc.held ? (const volatile int *)bc.view.buf : NULL};
    b.n_points = N;
    b.out = calloc(N > 0 ? (size_t)N : 1, sizeof(point_out));
    if (!b.out) { PyErr_NoMemory(); goto done; }
    pthread_mutex_init(&b.lock, NULL);
    int nt = nthreads;
    if (nt > N) nt = N > 0 ? (int)N : 1;
    int thread_error = 0;
    /* sigint: a Ctrl-C during the call sets the cancel flag instead of reaching Python's
     * handler (restored afterwards); the caller turns the flag into its KeyboardInterrupt */
    struct sigaction sa_old;
    int sig_installed = 0;
    if (sigint && bc.held) {
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_sigint;
        sigemptyset(&sa.sa_mask);
        sigint_cancel = (volatile int *)bc.view.buf;
        sig_installed = sigaction(SIGINT, &sa, &sa_old) == 0;
    }
    Py_BEGIN_ALLOW_THREADS
    pthread_t *tid = nt > 1 ? malloc(sizeof(pthread_t) * (size_t)(nt - 1)) : NULL;
    int started = 0;
    if (nt > 1 && tid)
        for (; started < nt - 1; ++started)
            if (pthread_create(&tid[started], NULL, worker, &b) != 0) break;
    worker(&b);
    for (int k = 0; k < started; ++k) pthread_join(tid[k], NULL);
    free(tid);
    (void)thread_error;
    Py_END_ALLOW_THREADS
    if (sig_installed) sigaction(SIGINT, &sa_old, NULL);
    sigint_cancel = NULL;
    pthread_mutex_destroy(&b.lock);

    result = PyList_New(N);
    if (result) {
        for (Py_ssize_t i = 0; i < N; ++i) {
            PyObject *d = point_dict(&b.out[i], n_eval, b.with_metrics);
            if (!d) { Py_CLEAR(result); break; }
            PyList_SET_ITEM(result, i, d);
        }
    }
    for (Py_ssize_t i = 0; i < N; ++i) {
        hyb_result_free(&b.out[i].res);
        free(b.out[i].rec.t);
        free(b.out[i].rec.x);
        free(b.out[i].rec.y);
    }
    free(b.out);
done:
    buf_release(&bc);
    buf_release(&bp);
    buf_release(&bx);
    buf_release(&ba);
    buf_release(&bt);
    buf_release(&be);
    return result;
}

/* ------------------------------------------------------------------ built-in test problems */

typedef struct {
    int kind;      /* 0 Van der Pol, 1 Robertson, 2 Prothero-Robinson, 3 square-root crossing */
    double mu;
    double fail_lo, fail_hi; /* f fails for t in (fail_lo, fail_hi) (test_redo) */
} test_ctx;

static int test_f(void *ctx, double t, const double *y, double *f) {
    const test_ctx *c = ctx;
    if (t > c->fail_lo && t < c->fail_hi) return 1;
    switch (c->kind) {
    case 0: /* y1' = y2, y2' = mu (1 - y1^2) y2 - y1 */
        f[0] = y[1];
        f[1] = c->mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
        return 0;
    case 1: /* Robertson's chemical kinetics */
        f[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
        f[2] = 3e7 * y[1] * y[1];
        f[1] = -f[0] - f[2];
        return 0;
    case 2: /* y' = mu (y - sin t) + cos t: exact y = sin t from y(0) = 0 */
        f[0] = c->mu * (y[0] - sin(t)) + cos(t);
        return 0;
    case 3: /* y1' = -1, y2' = mu sqrt(max(y1, 0)): not smooth where y1 reaches 0 */
        f[0] = -1.0;
        f[1] = c->mu * sqrt(fmax(y[0], 0.0));
        return 0;
    }
    return 1;
}

static int test_jac(void *ctx, double t, const double *y, double *J) {
    const test_ctx *c = ctx;
    (void)t;
    switch (c->kind) {
    case 0:
        J[0] = 0.0; J[1] = -2.0 * c->mu * y[0] * y[1] - 1.0;
        J[2] = 1.0; J[3] = c->mu * (1.0 - y[0] * y[0]);
        return 0;
    case 1: /* column-major 3x3 */
        J[0] = -0.04; J[1] = 0.04; J[2] = 0.0;
        J[3] = 1e4 * y[2]; J[4] = -1e4 * y[2] - 6e7 * y[1]; J[5] = 6e7 * y[1];
        J[6] = 1e4 * y[1]; J[7] = -1e4 * y[1]; J[8] = 0.0;
        return 0;
    case 2:
        J[0] = c->mu;
        return 0;
    case 3:
        J[0] = 0.0; J[1] = y[0] > 0.0 ? 0.5 * c->mu / sqrt(y[0]) : 0.0;
        J[2] = 0.0; J[3] = 0.0;
        return 0;
    }
    return 1;
}

PyDoc_STRVAR(test_problem_doc,
"test_problem(name, y0, t_end, t_eval, rtol, atol, mu, max_steps, t0=0.0, stages=3) -> dict\n\n"
"Integrate a built-in problem from t0 to t_end with the same Radau IIA integrator:\n"
"'vdp' (Van der Pol, y2' = mu (1 - y1^2) y2 - y1), 'robertson', 'prothero'\n"
"(y' = mu (y - sin t) + cos t) or 'sqrt' (y1' = -1, y2' = mu sqrt(max(y1, 0)): not\n"
"smooth where y1 reaches 0). t_eval None: accepted step points; else dense output.\n"
"stages: Radau IIA with 3 stages (order 5) or 5 (order 9).\n"
"Returns status, t_stop, t (bytes or None), y (bytes, rows x n) and stats.");

static PyObject *test_problem(PyObject *self, PyObject *args, PyObject *kw) {
    static char *kwlist[] = {"name", "y0", "t_end", "t_eval", "rtol", "atol", "mu", "max_steps", "t0", "stages", NULL};
    const char *name;
    PyObject *o_y0, *o_teval;
    double t_end, rtol, atol, mu, t0 = 0.0;
    long long max_steps;
    int stages = 3;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "sOdOdddL|di", kwlist, &name, &o_y0, &t_end, &o_teval,
                                     &rtol, &atol, &mu, &max_steps, &t0, &stages))
        return NULL;
    if (stages != 3 && stages != 5) {
        PyErr_Format(PyExc_ValueError, "stages must be 3 or 5, got %d", stages);
        return NULL;
    }
    test_ctx c = {0, mu, 0.0, 0.0};
    int n;
    if (!strcmp(name, "vdp")) { c.kind = 0; n = 2; }
    else if (!strcmp(name, "robertson")) { c.kind = 1; n = 3; }
    else if (!strcmp(name, "prothero")) { c.kind = 2; n = 1; }
    else if (!strcmp(name, "sqrt")) { c.kind = 3; n = 2; }
    else {
        PyErr_Format(PyExc_ValueError, "name must be 'vdp', 'robertson', 'prothero' or 'sqrt', got '%s'", name);
        return NULL;
    }
    if (check_pos(t_end, "t_end") || check_rtol(rtol) || check_pos(atol, "atol")) return NULL;
    if (!isfinite(t0) || !(t0 < t_end)) {
        PyErr_SetString(PyExc_ValueError, "t0 must be finite and below t_end");
        return NULL;
    }
    if (!isfinite(mu)) { PyErr_SetString(PyExc_ValueError, "mu must be finite"); return NULL; }
    if (max_steps < 1) { PyErr_SetString(PyExc_ValueError, "max_steps must be >= 1"); return NULL; }
    buf by = {0}, bt = {0};
    Py_ssize_t shy = n;
    char shape_text[32];
    snprintf(shape_text, sizeof shape_text, "(%d,)", n);
    if (get_f64(o_y0, "y0", 1, &shy, &by, shape_text)) return NULL;
    long n_eval = -1;
    if (o_teval != Py_None) {
        if (get_t_eval(o_teval, t0, t_end, &bt)) { buf_release(&by); return NULL; }
        n_eval = (long)bt.view.shape[0];
    }
    r5_options opt;
    r5_default_options(&opt, n);
    opt.rtol = rtol;
    for (int i = 0; i < n; ++i) opt.atol[i] = atol;
    opt.max_steps = (long)max_steps;
    opt.stages = stages;
    r5_solver *s = malloc(sizeof *s);
    double *ts = NULL, *ys = NULL;
    long rows = 0, cap = 0;
    PyObject *d = NULL;
    int status;
    if (!s) { PyErr_NoMemory(); goto out; }
    /* a failed start (e.g. f not finite at y0) is a status, with the start point as the
     * trajectory in step mode (NaN rows for t_eval) */
    status = r5_init(s, n, test_f, test_jac, &c, &opt, t0, by.view.buf);
    if (n_eval >= 0) {
        cap = n_eval > 0 ? n_eval : 1;
        ys = malloc(sizeof(double) * n * cap);
        if (!ys) { PyErr_NoMemory(); goto out; }
        for (long k = 0; k < n * cap; ++k) ys[k] = NAN;
    } else {
        cap = 1024;
        ts = malloc(sizeof(double) * cap);
        ys = malloc(sizeof(double) * n * cap);
        if (!ts || !ys) { PyErr_NoMemory(); goto out; }
        ts[0] = t0;
        memcpy(ys, by.view.buf, sizeof(double) * n);
        rows = 1;
    }
    const double *te = n_eval >= 0 ? bt.view.buf : NULL;
    long next = 0;
    Py_BEGIN_ALLOW_THREADS
    if (status == R5_OK) {
        if (n_eval >= 0)
            while (next < n_eval && te[next] <= t0) { memcpy(ys + n * next, s->y, sizeof(double) * n); next++; }
        while (s->t < t_end) {
            status = r5_step(s, t_end);
            if (status != R5_OK) break;
            if (n_eval < 0) {
                if (rows == cap) {
                    cap *= 2;
                    double *a = realloc(ts, sizeof(double) * cap), *b = a ? realloc(ys, sizeof(double) * n * cap) : NULL;
                    if (a) ts = a;
                    if (b) ys = b;
                    if (!a || !b) { status = -1; break; }
                }
                ts[rows] = s->t;
                memcpy(ys + n * rows, s->y, sizeof(double) * n);
                rows++;
            } else {
                while (next < n_eval && te[next] <= s->t) {
                    if (te[next] >= s->t) memcpy(ys + n * next, s->y, sizeof(double) * n);
                    else r5_dense(s, te[next], ys + n * next);
                    next++;
                }
            }
        }
    }
    Py_END_ALLOW_THREADS
    if (status == -1) { PyErr_NoMemory(); goto out; }
    if (n_eval >= 0) rows = n_eval;
    d = PyDict_New();
    if (!d) goto out;
    PyObject *stats = PyDict_New();
    if (!stats) { Py_CLEAR(d); goto out; }
    dict_set(stats, "accepted", PyLong_FromLong(s->st.accepted));
    dict_set(stats, "rejected", PyLong_FromLong(s->st.rejected));
    dict_set(stats, "nfev", PyLong_FromLong(s->st.nfev));
    dict_set(stats, "njev", PyLong_FromLong(s->st.njev));
    dict_set(stats, "nlu", PyLong_FromLong(s->st.nlu));
    dict_set(stats, "newton_failures", PyLong_FromLong(s->st.newton_fail));
    dict_set(stats, "floor_steps", PyLong_FromLong(s->st.floor_steps));
    dict_set(d, "stats", stats);
    dict_set(d, "status", PyLong_FromLong(status));
    dict_set(d, "t_stop", PyFloat_FromDouble(s->t));
    if (n_eval < 0) dict_set(d, "t", bytes_of(ts, rows));
    else PyDict_SetItemString(d, "t", Py_None);
    dict_set(d, "y", bytes_of(ys, n * rows));
    if (PyErr_Occurred()) Py_CLEAR(d);
out:
    free(s);
    free(ts);
    free(ys);
    buf_release(&by);
    buf_release(&bt);
    return d;
}

PyDoc_STRVAR(test_redo_doc,
"test_redo(mu, h, thetas, fail_lo, fail_hi, fail_from) -> dict\n\n"
"One step of length h of 'prothero' (y' = mu (y - sin t) + cos t, y(0) = 0), then\n"
"r5_redo to t_k = thetas[k] h in turn; from redo fail_from on, f fails for t in\n"
"(fail_lo, fail_hi) h, so that a redo whose stages meet that window falls back to the\n"
"dense output. Returns t_step (the accepted step's end), y (state after each redo),\n"
"recomputed (r5_redo's result per redo) and dense (the accepted step's own dense\n"
"output at each t_k, taken before any redo).");

static int append_float(PyObject *list, double v) {
    PyObject *o = PyFloat_FromDouble(v);
    int rc = o ? PyList_Append(list, o) : -1;
    Py_XDECREF(o);
    return rc;
}

static PyObject *test_redo(PyObject *self, PyObject *args) {
    double mu, h, lo, hi;
    PyObject *o_th;
    int fail_from;
    if (!PyArg_ParseTuple(args, "ddOddi", &mu, &h, &o_th, &lo, &hi, &fail_from)) return NULL;
    if (check_pos(h, "h")) return NULL;
    if (!isfinite(mu)) { PyErr_SetString(PyExc_ValueError, "mu must be finite"); return NULL; }
    PyObject *seq = PySequence_Fast(o_th, "thetas must be a sequence");
    if (!seq) return NULL;
    const Py_ssize_t m = PySequence_Fast_GET_SIZE(seq);
    test_ctx c = {2, mu, 0.0, 0.0};
    r5_options opt;
    r5_default_options(&opt, 1);
    opt.h_init = h;
    double y0 = 0.0;
    r5_solver *s = malloc(sizeof *s);
    PyObject *d = NULL, *ly = PyList_New(0), *lr = PyList_New(0), *ld = PyList_New(0);
    if (!s || !ly || !lr || !ld) { if (!PyErr_Occurred()) PyErr_NoMemory(); goto out; }
    if (r5_init(s, 1, test_f, test_jac, &c, &opt, 0.0, &y0) != R5_OK || r5_step(s, h) != R5_OK) {
        PyErr_SetString(PyExc_RuntimeError, "test_redo: the first step failed");
        goto out;
    }
    const double t0 = s->t_prev, hs = s->t - s->t_prev;
    for (Py_ssize_t k = 0; k < m; ++k) {  /* the accepted step's dense output, before any redo */
        double th = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, k)), yd;
        if (PyErr_Occurred()) goto out;
        r5_dense(s, t0 + th * hs, &yd);
        if (append_float(ld, yd)) goto out;
    }
    for (Py_ssize_t k = 0; k < m; ++k) {
        double th = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, k));
        if (k >= fail_from) { c.fail_lo = t0 + lo * hs; c.fail_hi = t0 + hi * hs; }
        int rec = r5_redo(s, t0 + th * hs);
        c.fail_lo = c.fail_hi = 0.0;
        if (append_float(ly, s->y[0]) || PyList_Append(lr, rec ? Py_True : Py_False)) goto out;
    }
    d = Py_BuildValue("{s:d,s:O,s:O,s:O,s:i}", "t_step", t0 + hs, "y", ly, "recomputed", lr,
                      "dense", ld, "status", s->status);
out:
    free(s);
    Py_XDECREF(ly); Py_XDECREF(lr); Py_XDECREF(ld);
    Py_DECREF(seq);
    return d;
}

PyDoc_STRVAR(radau_tableau_doc,
"radau_tableau(stages) -> dict\n\n"
"The integrator's Radau IIA coefficients for 3 or 5 stages, as computed at its start:\n"
"c (nodes), A, T and Ti (row-major lists: A^{-1} = T Lambda Ti), gam, alp, bet (Lambda's\n"
"real eigenvalue and complex pairs alp +- i bet), g0 and e (error-estimate weights), vinv\n"
"(dense output from the stage increments).");

static PyObject *float_list(const double *v, int n) {
    PyObject *l = PyList_New(n);
    for (int i = 0; l && i < n; ++i) {
        PyObject *o = PyFloat_FromDouble(v[i]);
        if (!o) { Py_DECREF(l); return NULL; }
        PyList_SET_ITEM(l, i, o);
    }
    return l;
}

static PyObject *radau_tableau(PyObject *self, PyObject *args) {
    int stages;
    if (!PyArg_ParseTuple(args, "i", &stages)) return NULL;
    r5_tableau t;
    if (r5_make_tableau(stages, &t)) {
        PyErr_Format(PyExc_ValueError, "stages must be 3 or 5, got %d", stages);
        return NULL;
    }
    const int s = t.s, ss = s * s;
    return Py_BuildValue("{s:i,s:N,s:N,s:N,s:N,s:d,s:N,s:N,s:d,s:N,s:N}", "stages", s,
                         "c", float_list(t.c, s), "A", float_list(t.A, ss), "T", float_list(t.T, ss),
                         "Ti", float_list(t.Ti, ss), "gam", t.gam, "alp", float_list(t.alp, t.npair),
                         "bet", float_list(t.bet, t.npair), "g0", t.g0, "e", float_list(t.e, s),
                         "vinv", float_list(t.vinv, ss));
}

/* ------------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"simulate_batch", (PyCFunction)(void (*)(void))simulate_batch, METH_VARARGS | METH_KEYWORDS,
     simulate_batch_doc},
    {"test_problem", (PyCFunction)(void (*)(void))test_problem, METH_VARARGS | METH_KEYWORDS,
     test_problem_doc},
    {"test_redo", test_redo, METH_VARARGS, test_redo_doc},
    {"radau_tableau", radau_tableau, METH_VARARGS, radau_tableau_doc},
    {NULL, NULL, 0, NULL},
};

/* The module's name below the package vibrissa: _core for the rod; each other plant's
 * extension is built with -DVIB_MODULE=<its name> (setup.py, vibrissa.compile). */
#ifndef VIB_MODULE
#define VIB_MODULE _core
#endif
#define VIB_STR_(x) #x
#define VIB_STR(x) VIB_STR_(x)
#define VIB_INIT_(name) PyInit_##name
#define VIB_INIT(name) VIB_INIT_(name)

static struct PyModuleDef moddef = {
    PyModuleDef_HEAD_INIT, "vibrissa." VIB_STR(VIB_MODULE),
    "Compiled closed-loop integrator: Radau IIA (3 or 5 stages) with the hybrid adaptor automaton.",
    -1, methods,
};

/* A tuple of n names: from `names`, the automata's names (automata), or the status names. */
static PyObject *name_tuple(int n, const char *const *names, int automata) {
    PyObject *t = PyTuple_New(n);
    for (int k = 0; t && k < n; ++k) {
        const char *s = names ? names[k] : automata ? VIB_AUTOMATA[k].name : hyb_status_name(k);
        PyObject *u = PyUnicode_FromString(s);
        if (!u) { Py_CLEAR(t); break; }
        PyTuple_SET_ITEM(t, k, u);
    }
    return t;
}

/* Add `value` (a new reference, or NULL after a failure) to `m` as `name`; on failure
 * the reference is dropped. Returns 0 on success. */
static int add_object(PyObject *m, const char *name, PyObject *value) {
    if (!value) return -1;
    if (PyModule_AddObject(m, name, value) < 0) {
        Py_DECREF(value);
        return -1;
    }
    return 0;
}

PyMODINIT_FUNC VIB_INIT(VIB_MODULE)(void) {
    PyObject *m = PyModule_Create(&moddef);
    if (!m) return NULL;
    if (PyModule_AddStringConstant(m, "PLANT", VIB_PLANT) < 0 ||
        PyModule_AddIntConstant(m, "NX", VIB_NX) < 0 ||
        PyModule_AddIntConstant(m, "NP", VIB_NP) < 0 ||
        PyModule_AddIntConstant(m, "NOUT", VIB_NOUT) < 0 ||
        PyModule_AddIntConstant(m, "MET_COUNT", VIB_NMET) < 0 ||
        add_object(m, "STATUS_NAMES", name_tuple(HYB_NSTATUS, NULL, 0)) ||
        add_object(m, "EVENT_RECORDS", name_tuple(VIB_NEVENTS, VIB_EVENT_RECORDS + 1, 0)) ||
        add_object(m, "MODE_NAMES", name_tuple(VIB_NMODES, VIB_MODE_NAMES, 0)) ||
        add_object(m, "STATE_NAMES", name_tuple(VIB_NX, VIB_STATE_NAMES, 0)) ||
        add_object(m, "AUTOMATA", name_tuple(VIB_NAUTOMATA, NULL, 1)) ||
        add_object(m, "COUNTER_NAMES", name_tuple(HYB_NCOUNTERS, HYB_COUNTER_NAMES, 0))) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
