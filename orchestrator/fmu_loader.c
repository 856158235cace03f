/* The binary in front of pythonfmu's in every built-in FMU: it brings the Python the FMU
 * needs into the process, then forwards the FMI 2.0 calls to pythonfmu's binary, which sits
 * next to it as binaries/linux64/libpythonfmu-export.so.
 *
 * pythonfmu's binary expects libpython in the process already (its Python symbols are
 * undefined), so a plain C host (a Modelica tool) cannot load it. On the first
 * fmi2Instantiate this loader
 *   1. uses the process's Python if there is one (fmpy, libcosimpy: a Python host);
 *   2. else takes the Python named by $KITEGUARD_PYTHON, or else the first python3 on PATH,
 *      runs it once to learn its version, sys.executable and shared libpython and whether
 *      it can import the modules the FMU needs (`requires` in
 *      resources/kiteguard_python.txt), loads that libpython with RTLD_GLOBAL and starts it
 *      as its executable would start (the same prefix, venv and site-packages); anything
 *      missing fails fmi2Instantiate with an fmi2Error message that says what and names
 *      the variable;
 *   3. loads pythonfmu's binary, whose Python symbols now resolve.
 * Nothing in the FMU names a path of the machine that built it.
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
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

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
static char python_executable[4096]; /* the executable of the Python load_python found */

/* ---- Python ------------------------------------------------------------------------------ */

/* The value of `key` in `text` ("key value" lines; a bare "key" has value ""); 0 if absent. */
static int field(const char *text, const char *key, char *out, size_t n)
{
    size_t k = strlen(key);
    for (const char *line = text; *line; line += strcspn(line, "\n"), line += *line == '\n') {
        if (strncmp(line, key, k) == 0 && (line[k] == ' ' || line[k] == '\n' || !line[k])) {
            const char *value = line[k] == ' ' ? line + k + 1 : line + k;
            snprintf(out, n, "%.*s", (int)strcspn(value, "\r\n"), value);
            return 1;
        }
    }
    out[0] = '\0';
    return 0;
}

/* The text of the resources' kiteguard_python.txt, or "" if there is none. */
static void read_config(const char *resources, char *out, size_t n)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/" CONFIG_FILE, resources);
    FILE *f = fopen(path, "r");
    size_t k = f ? fread(out, 1, n - 1, f) : 0;
    out[k] = '\0';
    if (f) fclose(f);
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

/* Start the interpreter as `executable` would start (its sys.prefix, venv and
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

/* ---- finding a Python for a host without one ------------------------------------------ */
#define PYTHON_VARIABLE "KITEGUARD_PYTHON"
#define STR(x) #x
#define XSTR(x) STR(x)
#define NEEDED_PYTHON XSTR(PY_MAJOR_VERSION) "." XSTR(PY_MINOR_VERSION)
#define HINT "; set " PYTHON_VARIABLE " to the python3 of a Python " NEEDED_PYTHON \
             " environment where kiteguard is installed"

/* Run by the candidate with the modules the FMU needs as arguments: what the loader must
 * know to start it in this process. */
static const char PROBE[] =
    "import importlib.util, os, sys, sysconfig\n"
    "lib = os.path.join(sysconfig.get_config_var('LIBDIR') or '',\n"
    "                   sysconfig.get_config_var('INSTSONAME') or '')\n"
    "print('version', '%d.%d' % sys.version_info[:2], sys.version.split()[0])\n"
    "print('executable', sys.executable)\n"
    "print('libpython', lib if '.so' in os.path.basename(lib) and os.path.isfile(lib) else '')\n"
    "print('missing', ', '.join(m for m in sys.argv[1:]\n"
    "                           if importlib.util.find_spec(m) is None))\n";

/* The Python to start: $KITEGUARD_PYTHON, else the first python3 on PATH. `origin` says
 * which, for messages. */
static int choose_python(char *python, size_t n, char *origin, size_t m)
{
    const char *chosen = getenv(PYTHON_VARIABLE), *path = getenv("PATH");
    if (chosen && *chosen) {
        snprintf(python, n, "%s", chosen);
        snprintf(origin, m, PYTHON_VARIABLE "=%s", chosen);
        return 1;
    }
    for (const char *dir = path ? path : ""; *dir; dir += strcspn(dir, ":"), dir += *dir == ':') {
        int k = (int)strcspn(dir, ":");
        snprintf(python, n, "%.*s/python3", k, k ? dir : ".");
        if (access(python, X_OK) == 0) {
            snprintf(origin, m, "%s (the python3 on PATH)", python);
            return 1;
        }
    }
    snprintf(load_error, sizeof load_error, "there is no Python in this process, "
             PYTHON_VARIABLE " is not set and there is no python3 on PATH (%s)" HINT,
             path ? path : "unset");
    return 0;
}

/* Run `python` with PROBE and `modules` (space-separated); its output in `out`. */
static int probe(const char *python, const char *origin, const char *modules, char *out,
                 size_t n)
{
    char names[4096], *argv[64], *save = NULL;
    int argc = 0, fds[2], status = 0;
    argv[argc++] = (char *)python;
    argv[argc++] = "-c";
    argv[argc++] = (char *)PROBE;
    snprintf(names, sizeof names, "%s", modules);
    for (char *m = strtok_r(names, " ", &save); m && argc < 63; m = strtok_r(NULL, " ", &save))
        argv[argc++] = m;
    argv[argc] = NULL;
    if (pipe2(fds, O_CLOEXEC) != 0) {
        snprintf(load_error, sizeof load_error, "cannot run %s: %s", origin, strerror(errno));
        return 0;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    pid_t pid;
    int error = posix_spawn(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    size_t k = 0;
    ssize_t got = 1;
    while (!error && got > 0) { /* read to the end, keeping what fits */
        char chunk[4096];
        got = read(fds[0], chunk, sizeof chunk);
        if (got < 0 && errno == EINTR) { got = 1; continue; }
        for (ssize_t i = 0; i < got && k + 1 < n; i++) out[k++] = chunk[i];
    }
    out[k] = '\0';
    close(fds[0]);
    if (error) {
        snprintf(load_error, sizeof load_error, "cannot run %s: %s" HINT, origin,
                 strerror(error));
        return 0;
    }
    /* a host that ignores SIGCHLD leaves no status to wait for: the output decides */
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    char version[64];
    if (!field(out, "version", version, sizeof version)
        || (WIFEXITED(status) && WEXITSTATUS(status) != 0)) {
        snprintf(load_error, sizeof load_error, "%s did not run as a Python (exit status %d)"
                 HINT, origin, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return 0;
    }
    return 1;
}

/* Load and start the Python a host without one needs: choose it, ask it where its libpython
 * is and whether it has the FMU's modules, load that libpython with RTLD_GLOBAL. */
static void *load_python(const char *resources)
{
    char config[8192], modules[4096], python[4096], origin[4200], answer[16384];
    char version[64], executable[4096], libpython[4096], missing[4096];
    read_config(resources, config, sizeof config);
    field(config, "requires", modules, sizeof modules);
    if (!choose_python(python, sizeof python, origin, sizeof origin)
        || !probe(python, origin, modules, answer, sizeof answer))
        return NULL;
    field(answer, "version", version, sizeof version);
    field(answer, "executable", executable, sizeof executable);
    field(answer, "libpython", libpython, sizeof libpython);
    field(answer, "missing", missing, sizeof missing);
    if (strncmp(version, NEEDED_PYTHON " ", strlen(NEEDED_PYTHON " ")) != 0) {
        const char *release = strchr(version, ' '); /* "3.12 3.12.1": the second word */
        snprintf(load_error, sizeof load_error, "%s is Python %s, the FMU needs Python "
                 NEEDED_PYTHON HINT, origin, release ? release + 1 : version);
        return NULL;
    }
    if (!libpython[0]) {
        snprintf(load_error, sizeof load_error, "%s has no shared libpython (a Python built "
                 "without --enable-shared runs these FMUs in Python hosts only)" HINT, origin);
        return NULL;
    }
    if (missing[0]) {
        snprintf(load_error, sizeof load_error, "%s cannot import %s, which the FMU needs: "
                 "install kiteguard there" HINT, origin, missing);
        return NULL;
    }
    void *handle = dlopen(libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    if (!handle) {
        snprintf(load_error, sizeof load_error, "cannot load the libpython of %s: %s", origin,
                 dlerror());
        return NULL;
    }
    snprintf(python_executable, sizeof python_executable, "%s", executable);
    return handle;
}

/* Python in the process, started: the host's, or else the one load_python finds. */
static int ensure_python(const char *resources)
{
    void *python = RTLD_DEFAULT;
    const char *where = "the host's Python";
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        if (!(python = load_python(resources))) return 0;
        where = python_executable;
    }
    if (!python_ok(python, where)) return 0;
    int (*is_initialized)(void) = (int (*)(void))dlsym(python, "Py_IsInitialized");
    if (is_initialized()) return 1;
    return start_python(python, python_executable[0] ? python_executable : "python3");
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
