/*
 * Compiled fixed-step algorithm of the kiteguard master.
 *
 * Python (orchestrator/plan.py) fills the structures below once per System, with
 * ctypes mirrors of the same layout; this file walks them: the Gauss-Seidel loop, the
 * gathers and scatters between the signal bus and the components, the noise feed, the
 * NaN/Inf check and the row recorder, without a Python call per step for FMU slaves.
 *
 * Two kinds of slave:
 *   SLAVE_FMU        an FMI 2.0 co-simulation instance: fmi2Set*, fmi2DoStep, fmi2Get*
 *                    through its entry points, with a unit transform per variable;
 *   SLAVE_IN_PROCESS a built-in model object: its float64 `inputs` are copied from the
 *                    bus, its compiled step (a C function, fmus/common/compiled.py) or
 *                    else its Python `step(t, h)` is called, its `outputs` copied back.
 * The GIL stays held: pythonfmu slaves re-enter it with PyGILState_Ensure.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* The status table, exported to Python as module constants. */
enum { OK = 0, FAIL_SET = 1, FAIL_STEP = 2, FAIL_GET = 3, FAIL_NOT_FINITE = 4,
       FAIL_EXCEPTION = 5, STOPPED = 6 };
enum { KIND_REAL = 0, KIND_INTEGER = 1, KIND_BOOLEAN = 2 };
enum { SLAVE_FMU = 0, SLAVE_IN_PROCESS = 1 };
enum { FMI_WARNING = 1, FMI_DISCARD = 2 };
enum { COMPILED_PYTHON = -2 };  /* a compiled step's "take this step in Python" */

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*set_int_fn)(void *, const unsigned int *, size_t, const int *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*get_int_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int64_t (*compiled_step_fn)(double, double, double **);

/* A built-in model's step as a C function on its arrays; function NULL: call Python. */
typedef struct {
    void *function;              /* int64 step(t, h, arrays): 0 ok, COMPILED_PYTHON, else a
                                  * failure status */
    double **arrays;
} CompiledStep;

/* One fmi2Set<kind> or fmi2Get<kind> call over n variables of an FMU slave. */
typedef struct {
    int64_t kind;                /* KIND_* */
    void *function;              /* fmi2SetReal, fmi2GetInteger, ... */
    const unsigned int *vrs;     /* value references */
    int64_t n;
    void *values;                /* double[n] or int[n] scratch */
    const int64_t *bus_index;    /* bus position of each variable */
    const double *scale;         /* fmu = scale * si + offset; NULL when identity */
    const double *offset;
    const int64_t *add_index;    /* NULL, or per variable a bus position whose value is added
                                  * to the input (sensor noise; -1: none) */
} Group;

typedef struct {
    int64_t kind;                /* SLAVE_* */
    int64_t every;               /* steps every `every` base steps */
    double step_size;
    /* SLAVE_FMU */
    void *handle;
    void *do_step;
    int64_t n_set, n_get;
    Group *groups;               /* n_set set groups, then n_get get groups */
    /* SLAVE_IN_PROCESS */
    PyObject *step;              /* bound method step(t, h) */
    double *inputs;
    const int64_t *input_index;  /* bus position of each input */
    const int64_t *input_add;    /* NULL, or per input a bus position added to it (-1: none) */
    int64_t n_inputs;
    double *outputs;
    const int64_t *output_index;
    int64_t n_outputs;
    const CompiledStep *compiled;  /* NULL or function NULL: the Python step */
} Slave;

typedef struct {
    double *bus;
    int64_t bus_size;
    double h;                    /* base step */
    int64_t n_slaves;
    Slave *slaves;               /* in stepping order */
    /* noise feed: bus[noise_index + k] = theta[sample][k], sample = floor(rate t) */
    const double *theta;
    int64_t theta_rows, theta_columns, noise_index;
    double noise_rate;
    /* recorder: a row of bus[log_index] after every log_every-th base step */
    double *log;
    const int64_t *log_index;
    int64_t log_columns, log_every, log_rows;
    int64_t check_finite;
    /* stop condition, tested at every recorded row: bus[stop_index] > stop_above */
    int64_t stop_index;          /* -1: none */
    double stop_above;
    /* per-step peaks: peak[k] = the largest bus[peak_index[k]] after a base step at whose
     * start rint(bus[peak_gate[k]]) was a bit of peak_mask[k] (gate -1: every step); what
     * a component stepping before the gate's writer sees, between the recorded rows */
    double *peak;
    const int64_t *peak_index, *peak_gate, *peak_mask;
    int64_t *peak_open;          /* scratch: the gates at the step's start */
    int64_t n_peaks;
} Plan;

/* What a call returns: how far it got and, on a failure, where. */
typedef struct {
    int64_t steps_done, rows_done, code, slave, status, kind;
} Outcome;

static int set_group(void *handle, const Group *g, const double *bus)
{
    if (g->kind == KIND_REAL) {
        double *values = g->values;
        for (int64_t j = 0; j < g->n; j++) {
            double x = bus[g->bus_index[j]];
            if (g->add_index && g->add_index[j] >= 0)
                x += bus[g->add_index[j]];
            values[j] = g->scale ? g->scale[j] * x + g->offset[j] : x;
        }
        return ((set_real_fn)g->function)(handle, g->vrs, (size_t)g->n, values);
    }
    int *values = g->values;
    for (int64_t j = 0; j < g->n; j++) {
        double x = bus[g->bus_index[j]];
        values[j] = g->kind == KIND_BOOLEAN ? x != 0.0 : (int)x;
    }
    return ((set_int_fn)g->function)(handle, g->vrs, (size_t)g->n, values);
}

static int get_group(void *handle, const Group *g, double *bus)
{
    int status;
    if (g->kind == KIND_REAL) {
        double *values = g->values;
        status = ((get_real_fn)g->function)(handle, g->vrs, (size_t)g->n, values);
        for (int64_t j = 0; j < g->n; j++)
            bus[g->bus_index[j]] = g->scale ? (values[j] - g->offset[j]) / g->scale[j]
                                            : values[j];
    } else {
        int *values = g->values;
        status = ((get_int_fn)g->function)(handle, g->vrs, (size_t)g->n, values);
        for (int64_t j = 0; j < g->n; j++)
            bus[g->bus_index[j]] = (double)values[j];
    }
    return status;
}

static void fail(Outcome *out, int64_t code, int64_t slave, int64_t status, int64_t kind)
{
    out->code = code;
    out->slave = slave;
    out->status = status;
    out->kind = kind;
}

/* Set (direction 0) or get (1) the bus variables of one slave. */
static int exchange_slave(const Plan *plan, int64_t c, int direction, Outcome *out)
{
    const Slave *s = &plan->slaves[c];
    double *bus = plan->bus;
    if (s->kind == SLAVE_IN_PROCESS) {
        if (direction)
            for (int64_t j = 0; j < s->n_outputs; j++)
                bus[s->output_index[j]] = s->outputs[j];
        else
            for (int64_t j = 0; j < s->n_inputs; j++)
                s->inputs[j] = bus[s->input_index[j]] +
                    (s->input_add && s->input_add[j] >= 0 ? bus[s->input_add[j]] : 0.0);
        return 0;
    }
    const int64_t first = direction ? s->n_set : 0;
    const int64_t last = direction ? s->n_set + s->n_get : s->n_set;
    for (int64_t k = first; k < last; k++) {
        const Group *g = &s->groups[k];
        int status = direction ? get_group(s->handle, g, bus) : set_group(s->handle, g, bus);
        if (status > FMI_WARNING) {
            fail(out, direction ? FAIL_GET : FAIL_SET, c, status, g->kind);
            return 1;
        }
    }
    return 0;
}

/* One slave's step from t: inputs in, step, outputs out. Returns 0 on success, 1 on a
 * failure recorded in `out`, 2 when a Python exception must propagate. */
static int step_slave(const Plan *plan, int64_t c, double t, Outcome *out)
{
    const Slave *s = &plan->slaves[c];
    if (exchange_slave(plan, c, 0, out))
        return 1;
    if (s->kind == SLAVE_IN_PROCESS) {
        int64_t status = COMPILED_PYTHON;
        if (s->compiled && s->compiled->function)
            status = ((compiled_step_fn)s->compiled->function)(t, s->step_size,
                                                               s->compiled->arrays);
        if (status != COMPILED_PYTHON) {
            if (status) {
                fail(out, FAIL_EXCEPTION, c, status, -1);  /* != 0: the compiled step's */
                return 1;
            }
            return exchange_slave(plan, c, 1, out);
        }
        PyObject *result = PyObject_CallFunction(s->step, "dd", t, s->step_size);
        if (result == NULL) {
            fail(out, FAIL_EXCEPTION, c, 0, -1);
            if (!PyErr_ExceptionMatches(PyExc_Exception))
                return 2;  /* KeyboardInterrupt, SystemExit: let it propagate */
            PyErr_Clear();  /* the slave keeps the message */
            return 1;
        }
        Py_DECREF(result);
    } else {
        int status = ((do_step_fn)s->do_step)(s->handle, t, s->step_size, 1);
        if (status > FMI_WARNING) {
            fail(out, FAIL_STEP, c, status, -1);
            return 1;
        }
    }
    return exchange_slave(plan, c, 1, out);
}

static void feed_noise(const Plan *plan, double t)
{
    if (plan->theta == NULL)
        return;
    int64_t sample = (int64_t)(t * plan->noise_rate + 1e-9);
    if (sample >= plan->theta_rows)
        sample = plan->theta_rows - 1;
    for (int64_t k = 0; k < plan->theta_columns; k++)
        plan->bus[plan->noise_index + k] = plan->theta[plan->theta_columns * sample + k];
}

static int bus_finite(const Plan *plan)
{
    double total = 0.0;
    for (int64_t j = 0; j < plan->bus_size; j++)
        total += plan->bus[j];
    return isfinite(total);
}

static void record(const Plan *plan, Outcome *out)
{
    if (out->rows_done >= plan->log_rows)
        return;
    double *dst = plan->log + out->rows_done * plan->log_columns;
    for (int64_t j = 0; j < plan->log_columns; j++)
        dst[j] = plan->bus[plan->log_index[j]];
    out->rows_done++;
}

static void open_peaks(const Plan *plan)
{
    for (int64_t k = 0; k < plan->n_peaks; k++) {
        int64_t gate = plan->peak_gate[k];
        double value = gate < 0 ? 0.0 : rint(plan->bus[gate]);
        plan->peak_open[k] = gate < 0 || (value >= 0.0 && value < 63.0
                                         && (plan->peak_mask[k] >> (int64_t)value) & 1);
    }
}

static void close_peaks(const Plan *plan)
{
    for (int64_t k = 0; k < plan->n_peaks; k++) {
        double value = plan->bus[plan->peak_index[k]];
        if (plan->peak_open[k] && value > plan->peak[k])
            plan->peak[k] = value;
    }
}

static Plan *plan_of(PyObject *args, long long *a, long long *b, Outcome **out)
{
    unsigned long long plan_address, outcome_address;
    if (!PyArg_ParseTuple(args, "KKLL", &plan_address, &outcome_address, a, b))
        return NULL;
    *out = (Outcome *)(intptr_t)outcome_address;
    return (Plan *)(intptr_t)plan_address;
}

/* exchange(plan, outcome, slave, direction) -> code: set (0) or get (1) one slave. */
static PyObject *exchange(PyObject *self, PyObject *args)
{
    long long c, direction;
    Outcome *out;
    Plan *plan = plan_of(args, &c, &direction, &out);
    if (plan == NULL)
        return NULL;
    out->code = OK;
    exchange_slave(plan, c, (int)direction, out);
    return PyLong_FromLongLong(out->code);
}

/* run(plan, outcome, first, last) -> code: base steps first..last-1, continuing
 * the outcome's row count; a row is recorded after every log_every-th step. */
static PyObject *run(PyObject *self, PyObject *args)
{
    long long first, last;
    Outcome *out;
    Plan *plan = plan_of(args, &first, &last, &out);
    if (plan == NULL)
        return NULL;
    out->code = OK;
    for (long long i = first; i < last; i++) {
        const double t = (double)i * plan->h;
        out->steps_done = i;
        feed_noise(plan, t);
        open_peaks(plan);
        for (int64_t c = 0; c < plan->n_slaves; c++) {
            if (i % plan->slaves[c].every)
                continue;
            int failed = step_slave(plan, c, t, out);
            if (failed == 2)
                return NULL;
            if (failed)
                return PyLong_FromLongLong(out->code);
        }
        out->steps_done = i + 1;
        close_peaks(plan);
        if (plan->check_finite && !bus_finite(plan)) {
            fail(out, FAIL_NOT_FINITE, -1, 0, -1);
            return PyLong_FromLongLong(out->code);
        }
        if ((i + 1) % plan->log_every == 0) {
            record(plan, out);
            if (plan->stop_index >= 0 && plan->bus[plan->stop_index] > plan->stop_above) {
                out->code = STOPPED;
                return PyLong_FromLongLong(out->code);
            }
        }
    }
    return PyLong_FromLongLong(out->code);
}

/* record(plan, outcome): one row of the bus now (the initial row). */
static PyObject *record_row(PyObject *self, PyObject *args)
{
    long long unused_a, unused_b;
    Outcome *out;
    Plan *plan = plan_of(args, &unused_a, &unused_b, &out);
    if (plan == NULL)
        return NULL;
    record(plan, out);
    Py_RETURN_NONE;
}

/* Sizes of the structures, so Python can check its ctypes mirrors. */
static PyObject *sizes(PyObject *self, PyObject *unused)
{
    return Py_BuildValue("{s:n,s:n,s:n,s:n,s:n}", "Group", (Py_ssize_t)sizeof(Group),
                         "Slave", (Py_ssize_t)sizeof(Slave), "Plan", (Py_ssize_t)sizeof(Plan),
                         "Outcome", (Py_ssize_t)sizeof(Outcome),
                         "CompiledStep", (Py_ssize_t)sizeof(CompiledStep));
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS, "run(plan, outcome, first, last): step base steps first..last-1."},
    {"exchange", exchange, METH_VARARGS,
     "exchange(plan, outcome, slave, direction): set (0) or get (1) one slave's variables."},
    {"record", record_row, METH_VARARGS, "record(plan, outcome, 0, 0): record one row now."},
    {"sizes", sizes, METH_NOARGS, "sizeof of Group, Slave, Plan, Outcome and CompiledStep."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_stepper", "Compiled fixed-step algorithm of the kiteguard master.",
    -1, methods,
};

PyMODINIT_FUNC PyInit__stepper(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    const struct { const char *name; long value; } constants[] = {
        {"OK", OK}, {"FAIL_SET", FAIL_SET}, {"FAIL_STEP", FAIL_STEP}, {"FAIL_GET", FAIL_GET},
        {"FAIL_NOT_FINITE", FAIL_NOT_FINITE}, {"FAIL_EXCEPTION", FAIL_EXCEPTION},
        {"STOPPED", STOPPED},
        {"KIND_REAL", KIND_REAL}, {"KIND_INTEGER", KIND_INTEGER},
        {"KIND_BOOLEAN", KIND_BOOLEAN}, {"SLAVE_FMU", SLAVE_FMU},
        {"SLAVE_IN_PROCESS", SLAVE_IN_PROCESS}, {"COMPILED_PYTHON", COMPILED_PYTHON},
    };
    for (size_t k = 0; k < sizeof constants / sizeof constants[0]; k++)
        if (PyModule_AddIntConstant(m, constants[k].name, constants[k].value) < 0)
            return NULL;
    return m;
}
