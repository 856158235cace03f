/* The binary in front of pythonfmu's in every built-in FMU: it brings the Python the FMU
 * needs into the process, then forwards the FMI 2.0 calls to pythonfmu's binary, which sits
 * next to it as binaries/linux64/libpythonfmu-export.so.
 *
 * pythonfmu's binary expects libpython in the process already (its Python symbols are
 * undefined), so a plain C host (a Modelica tool) cannot load it. On the first
 * fmi2Instantiate this loader
 *   1. uses the process's Python if there is one (fmpy, libcosimpy: a Python host);
 *   2. else loads the libpython recorded at build time (resources/kiteguard_python.txt)
 *      with RTLD_GLOBAL and starts it as the build's interpreter would start (its
 *      executable as program name: the same prefix, venv and site-packages);
 *   3. loads pythonfmu's binary, whose Python symbols now resolve.
 * Python is never finalised (numba's threads and pythonfmu's modules live until exit).
 *
 * Per instance it also mends what pythonfmu 0.7.0 gets wrong about status:
 *   - an error the slave logs (its only way to fail without raising) makes the call
 *     return fmi2Error (pythonfmu returns fmi2OK, or fmi2Discard for a failed step);
 *   - a Python exception makes pythonfmu free the slave but keep its pointers (any later
 *     call or fmi2FreeInstance on it corrupts memory): that instance is never called again,
 *     the call returns fmi2Error, and fmi2Reset replaces it with a new one;
 *   - after fmi2Error only fmi2Get*, fmi2Reset, fmi2FreeInstance and fmi2SetDebugLogging
 *     are accepted (FMI 2.0 error state); other calls return fmi2Error with a message;
 *   - logging: pythonfmu drops every message, errors too, while logging is off, and passes
 *     its text as a printf format; here errors always reach the host, '%' escaped as "%%";
 *   - at exit, pythonfmu's unload hook resets an already destroyed static (heap corruption
 *     in about one exit in ten): the loader calls that hook earlier, from atexit.
 *
 * Python.h is included for PyConfig's layout only; every Python function is looked up at
 * run time, so this library itself needs no libpython to load.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) ----------------------- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated }
    fmi2StatusKind;
typedef void (*fmi2Logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                           fmi2String, ...);
typedef struct {
    fmi2Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define CONFIG_FILE "kiteguard_python.txt"
#define REAL_BINARY "libpythonfmu-export.so"

/* ---- pythonfmu's entry points --------------------------------------------------------- */
#define REAL_FUNCTIONS(X)                                                                    \
    X(fmi2Component, Instantiate, (fmi2String, fmi2Type, fmi2String, fmi2String,            \
                                   const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean)) \
    X(void, FreeInstance, (fmi2Component))                                                   \
    X(fmi2Status, SetupExperiment, (fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,         \
                                    fmi2Boolean, fmi2Real))                                  \
    X(fmi2Status, EnterInitializationMode, (fmi2Component))                                  \
    X(fmi2Status, ExitInitializationMode, (fmi2Component))                                   \
    X(fmi2Status, Terminate, (fmi2Component))                                                \
    X(fmi2Status, Reset, (fmi2Component))                                                    \
    X(fmi2Status, GetReal, (fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *))  \
    X(fmi2Status, GetInteger, (fmi2Component, const fmi2ValueReference *, size_t,           \
                               fmi2Integer *))                                               \
    X(fmi2Status, GetBoolean, (fmi2Component, const fmi2ValueReference *, size_t,           \
                               fmi2Boolean *))                                               \
    X(fmi2Status, GetString, (fmi2Component, const fmi2ValueReference *, size_t,            \
                              fmi2String *))                                                 \
    X(fmi2Status, SetReal, (fmi2Component, const fmi2ValueReference *, size_t,             \
                            const fmi2Real *))                                               \
    X(fmi2Status, SetInteger, (fmi2Component, const fmi2ValueReference *, size_t,          \
                               const fmi2Integer *))                                         \
    X(fmi2Status, SetBoolean, (fmi2Component, const fmi2ValueReference *, size_t,          \
                               const fmi2Boolean *))                                         \
    X(fmi2Status, SetString, (fmi2Component, const fmi2ValueReference *, size_t,           \
                              const fmi2String *))                                           \
    X(fmi2Status, DoStep, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean))                  \
    X(fmi2Status, GetRealStatus, (fmi2Component, fmi2StatusKind, fmi2Real *))                \
    X(fmi2Status, GetBooleanStatus, (fmi2Component, fmi2StatusKind, fmi2Boolean *))

#define DECLARE(ret, name, args) ret(*name) args;
static struct {
    REAL_FUNCTIONS(DECLARE)
    void (*finalize)(void);
} real;

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded;           /* 1 once pythonfmu's binary is loaded */
static char load_error[10000]; /* why loading failed, if it did */

/* ---- Python ------------------------------------------------------------------------------ */

/* The value of `key` in the resources' kiteguard_python.txt ("key value" lines), or "". */
static void config_value(const char *resources, const char *key, char *out, size_t n)
{
    char path[4096], line[4096];
    size_t k = strlen(key);
    out[0] = '\0';
    snprintf(path, sizeof path, "%s/" CONFIG_FILE, resources);
    FILE *f = fopen(path, "r");
    if (!f) return;
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, key, k) == 0 && line[k] == ' ') {
            line[strcspn(line, "\r\n")] = '\0';
            snprintf(out, n, "%s", line + k + 1);
            break;
        }
    }
    fclose(f);
}

static int python_ok(void *python, const char *where)
{
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(python, "Py_GetVersion");
    char expected[16];
    snprintf(expected, sizeof expected, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (!get_version) {
        snprintf(load_error, sizeof load_error, "%s has no Py_GetVersion", where);
        return 0;
    }
    if (strncmp(get_version(), expected, strlen(expected)) != 0) {
        snprintf(load_error, sizeof load_error, "the FMU needs Python %d.%d, %s is Python %.20s",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION, where, get_version());
        return 0;
    }
    return 1;
}

/* Start the interpreter as the build's executable would start (its sys.prefix, venv and
 * site-packages), without signal handlers and command line, and release the GIL. */
static int start_python(void *python, const char *executable)
{
#define LOOK_UP(name) __typeof__(name) *p_##name = (__typeof__(name) *)dlsym(python, #name)
    LOOK_UP(PyConfig_InitPythonConfig);
    LOOK_UP(PyConfig_SetBytesString);
    LOOK_UP(Py_InitializeFromConfig);
    LOOK_UP(PyConfig_Clear);
    LOOK_UP(PyStatus_Exception);
    LOOK_UP(PyEval_SaveThread);
#undef LOOK_UP
    if (!p_PyConfig_InitPythonConfig || !p_PyConfig_SetBytesString || !p_Py_InitializeFromConfig
        || !p_PyConfig_Clear || !p_PyStatus_Exception || !p_PyEval_SaveThread) {
        snprintf(load_error, sizeof load_error, "libpython lacks the PyConfig functions");
        return 0;
    }
    PyConfig config;
    p_PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0; /* the host owns the signals */
    config.parse_argv = 0;
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.program_name, executable);
    if (!p_PyStatus_Exception(status)) status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        snprintf(load_error, sizeof load_error, "Python did not start as %s: %s", executable,
                 status.err_msg ? status.err_msg : "(no message)");
        return 0;
    }
    p_PyEval_SaveThread();
    return 1;
}

/* Python in the process, started: the host's, or else the one the build recorded. */
static int ensure_python(const char *resources)
{
    void *python = RTLD_DEFAULT;
    const char *where = "the host's Python";
    char libpython[4096], executable[4096];
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        config_value(resources, "libpython", libpython, sizeof libpython);
        if (!libpython[0]) {
            snprintf(load_error, sizeof load_error, "there is no Python in this process and "
                     "the FMU names no shared libpython (%s/" CONFIG_FILE "): the Python that "
                     "built it has none, so it runs in Python hosts only", resources);
            return 0;
        }
        python = dlopen(libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        if (!python) {
            snprintf(load_error, sizeof load_error, "cannot load the FMU's Python: %s",
                     dlerror());
            return 0;
        }
        where = libpython;
    }
    if (!python_ok(python, where)) return 0;
    int (*is_initialized)(void) = (int (*)(void))dlsym(python, "Py_IsInitialized");
    if (is_initialized()) return 1;
    config_value(resources, "executable", executable, sizeof executable);
    return start_python(python, executable[0] ? executable : "python3");
}

static void finalize_pythonfmu(void)
{
    /* Leaves pythonfmu's static PyState pointer empty before its destructor runs. */
    real.finalize();
}

/* Python, then pythonfmu's binary next to this one; once per process. */
static int load(const char *resources)
{
    pthread_mutex_lock(&load_lock);
    if (!loaded && !load_error[0] && ensure_python(resources)) {
        Dl_info self;
        char path[4096];
        void *handle = NULL;
        if (dladdr((void *)&load, &self) && self.dli_fname) {
            snprintf(path, sizeof path, "%s", self.dli_fname);
            char *slash = strrchr(path, '/');
            snprintf(slash ? slash + 1 : path, sizeof path - (slash ? slash + 1 - path : 0),
                     "%s", REAL_BINARY);
            handle = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
        }
        if (!handle) {
            snprintf(load_error, sizeof load_error, "cannot load pythonfmu's binary: %s",
                     dlerror());
        } else {
            int missing = 0;
#define RESOLVE(ret, name, args) \
    missing |= !(*(void **)&real.name = dlsym(handle, "fmi2" #name));
            REAL_FUNCTIONS(RESOLVE)
#undef RESOLVE
            *(void **)&real.finalize = dlsym(handle, "finalizePythonInterpreter");
            if (missing || !real.finalize) {
                snprintf(load_error, sizeof load_error, "%s lacks FMI functions", path);
            } else {
                atexit(finalize_pythonfmu); /* runs before the binary's static destructors */
                loaded = 1;
            }
        }
    }
    int ok = loaded;
    pthread_mutex_unlock(&load_lock);
    return ok;
}

/* ---- instances --------------------------------------------------------------------------- */

typedef enum { LIVE, FAILED, BROKEN } State; /* FAILED: after fmi2Error; BROKEN: see top */

typedef struct {
    fmi2Component real;               /* pythonfmu's instance */
    State state;
    fmi2Status worst;                 /* worst status the slave logged in the current call */
    int logging;                      /* the host's fmi2SetDebugLogging / loggingOn */
    fmi2CallbackFunctions host;       /* the host's callbacks */
    fmi2CallbackFunctions callbacks;  /* what pythonfmu gets: logger wrapped, env = this */
    char *name, *guid, *resources_uri;
    fmi2Boolean visible;
} Instance;

/* To the host, a message is a printf format: the text goes with each '%' doubled (not as
 * a "%s" argument, which a ctypes callback such as fmpy's could not read). */
static void emit(Instance *inst, fmi2Status status, fmi2String category, fmi2String message)
{
    if (!inst->host.logger || !(inst->logging || status >= fmi2Error)) return;
    char *format = malloc(2 * strlen(message) + 1), *out = format;
    if (!format) return;
    for (const char *p = message; *p; p++) {
        if (*p == '%') *out++ = '%';
        *out++ = *p;
    }
    *out = '\0';
    inst->host.logger(inst->host.componentEnvironment, inst->name, status,
                      category ? category : "logAll", format);
    free(format);
}

/* pythonfmu's logger: the message is plain text (no format arguments are passed). */
static void on_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    Instance *inst = env;
    (void)name;
    if (status > inst->worst) inst->worst = status;
    emit(inst, status, category, message ? message : "");
}

static void complain(Instance *inst, const char *format, ...)
{
    char message[12000];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    emit(inst, fmi2Error, "logStatusError", message);
}

static int accepts(Instance *inst, const char *call, int in_failed_state)
{
    if (inst->state == LIVE || (inst->state == FAILED && in_failed_state)) {
        inst->worst = fmi2OK;
        return 1;
    }
    complain(inst, "%s refused: %s; call fmi2Reset or fmi2FreeInstance", call,
             inst->state == FAILED ? "an earlier call returned fmi2Error"
                                   : "the instance was discarded after a Python exception");
    return 0;
}

/* The status the host sees for pythonfmu's `status`, and the state it leaves. */
static fmi2Status finish(Instance *inst, fmi2Status status)
{
    if (status == fmi2Fatal) { /* a Python exception: pythonfmu freed the slave */
        inst->state = BROKEN;
        complain(inst, "the Python slave raised an exception, so pythonfmu freed it: "
                 "this instance is discarded; fmi2Reset makes a new one");
        return fmi2Error;
    }
    if (inst->worst >= fmi2Error && status < fmi2Error) status = fmi2Error;
    if (status >= fmi2Error) inst->state = FAILED;
    return status;
}

static char *copy(const char *s) { return strdup(s ? s : ""); }

/* resources path of an fmuResourceLocation URI (file:///a%20b, file:/a, or a plain path). */
static void resources_path(const char *uri, char *out, size_t n)
{
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
    size_t k = 0;
    for (; *p && k + 1 < n; k++) {
        unsigned int byte;
        if (p[0] == '%' && sscanf(p + 1, "%2x", &byte) == 1) { out[k] = (char)byte; p += 3; }
        else out[k] = *p++;
    }
    out[k] = '\0';
    if (k > 1 && out[k - 1] == '/') out[k - 1] = '\0';
}

static fmi2Component make_real(Instance *inst)
{
    return real.Instantiate(inst->name, fmi2CoSimulation, inst->guid, inst->resources_uri,
                            &inst->callbacks, inst->visible, 1);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String location, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean logging)
{
    char resources[4096], uri[4200];
    Instance probe = {0};
    probe.name = (char *)(name ? name : "");
    if (functions) probe.host = *functions;
    if (type != fmi2CoSimulation) {
        complain(&probe, "fmi2Instantiate: this FMU is for co-simulation only");
        return NULL;
    }
    resources_path(location ? location : "", resources, sizeof resources);
    if (!load(resources)) {
        complain(&probe, "fmi2Instantiate: %s", load_error);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->host = probe.host;
    inst->callbacks = probe.host;
    inst->callbacks.logger = on_log;
    inst->callbacks.componentEnvironment = inst;
    inst->logging = logging;
    inst->visible = visible;
    size_t k = 0; /* pythonfmu takes file:// + the path with spaces as %20 */
    k += snprintf(uri, sizeof uri, "file://");
    for (const char *p = resources; *p && k + 4 < sizeof uri; p++)
        k += *p == ' ' ? (size_t)snprintf(uri + k, sizeof uri - k, "%%20")
                       : (size_t)snprintf(uri + k, sizeof uri - k, "%c", *p);
    inst->name = copy(name);
    inst->guid = copy(guid);
    inst->resources_uri = copy(uri);
    inst->real = make_real(inst);
    if (!inst->real) {
        free(inst->name); free(inst->guid); free(inst->resources_uri); free(inst);
        return NULL;
    }
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = c;
    if (!inst) return;
    if (inst->state != BROKEN) real.FreeInstance(inst->real); /* a BROKEN one is left alone */
    free(inst->name); free(inst->guid); free(inst->resources_uri); free(inst);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories; /* the categories are pythonfmu's status names: all or none */
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = c;
    inst->worst = fmi2OK;
    if (inst->state == BROKEN) {
        fmi2Component fresh = make_real(inst);
        if (!fresh) return fmi2Error;
        inst->real = fresh; /* the broken one is never called again, nor freed */
        inst->state = LIVE;
        return fmi2OK;
    }
    inst->state = LIVE;
    return finish(inst, real.Reset(inst->real));
}

/* One forwarding function: check the state, call pythonfmu, settle the status. */
#define FORWARD(name, in_failed_state, params, args)                            \
    EXPORT fmi2Status fmi2##name params                                        \
    {                                                                          \
        Instance *inst = c;                                                    \
        if (!accepts(inst, "fmi2" #name, in_failed_state)) return fmi2Error;   \
        return finish(inst, real.name args);                                   \
    }
#define GETTER(name, type)                                                                    \
    FORWARD(name, 1, (fmi2Component c, const fmi2ValueReference vr[], size_t n, type value[]), \
            (inst->real, vr, n, value))
#define SETTER(name, type)                                                                    \
    FORWARD(name, 0, (fmi2Component c, const fmi2ValueReference vr[], size_t n,             \
                      const type value[]), (inst->real, vr, n, value))

FORWARD(SetupExperiment, 0, (fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                             fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop),
        (inst->real, tolerance_defined, tolerance, start, stop_defined, stop))
FORWARD(EnterInitializationMode, 0, (fmi2Component c), (inst->real))
FORWARD(ExitInitializationMode, 0, (fmi2Component c), (inst->real))
FORWARD(Terminate, 0, (fmi2Component c), (inst->real))
FORWARD(DoStep, 0, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_state),
        (inst->real, t, h, no_set_state))
FORWARD(GetRealStatus, 1, (fmi2Component c, fmi2StatusKind kind, fmi2Real *value),
        (inst->real, kind, value))
FORWARD(GetBooleanStatus, 1, (fmi2Component c, fmi2StatusKind kind, fmi2Boolean *value),
        (inst->real, kind, value))
GETTER(GetReal, fmi2Real)
GETTER(GetInteger, fmi2Integer)
GETTER(GetBoolean, fmi2Boolean)
GETTER(GetString, fmi2String)
SETTER(SetReal, fmi2Real)
SETTER(SetInteger, fmi2Integer)
SETTER(SetBoolean, fmi2Boolean)
SETTER(SetString, fmi2String)

/* ---- what pythonfmu does not support (canGetAndSetFMUstate etc. are false) ------------- */
static fmi2Status unsupported(fmi2Component c, const char *call)
{
    complain(c, "%s is not supported by this FMU", call);
    return fmi2Error;
}
#define UNSUPPORTED(name, params) \
    EXPORT fmi2Status fmi2##name params { return unsupported(c, "fmi2" #name); }
UNSUPPORTED(GetFMUstate, (fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(SetFMUstate, (fmi2Component c, fmi2FMUstate s))
UNSUPPORTED(FreeFMUstate, (fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n))
UNSUPPORTED(SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n))
UNSUPPORTED(DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s))
UNSUPPORTED(GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                       const fmi2ValueReference z[], size_t nz,
                                       const fmi2Real dv[], fmi2Real dz[]))
UNSUPPORTED(SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer order[], const fmi2Real value[]))
UNSUPPORTED(GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], fmi2Real value[]))
UNSUPPORTED(CancelStep, (fmi2Component c))
UNSUPPORTED(GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *s))
UNSUPPORTED(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v))
UNSUPPORTED(GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v))
