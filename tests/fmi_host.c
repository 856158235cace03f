/* A minimal FMI 2.0 co-simulation host in plain C, as a Modelica tool loads an FMU: no
 * Python linked, nothing preloaded. tests/test_fmi_host.py compiles and runs it.
 *
 *   fmi_host DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE [i:VR ...] [o:VR ...]
 *
 * dlopens DIR/binaries/linux64/MODEL_IDENTIFIER.so, instantiates, sets up, enters and
 * exits initialisation, does STEPS steps and terminates and frees. Every Real input i:VR is
 * set to 0 in initialisation mode and before each step; every Real output o:VR is read
 * after initialisation and after each step and must be finite. Prints the last outputs;
 * exit status 0 when every call returned fmi2OK and every output was finite.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Component;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void *step_finished;
    void *environment;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *category,
                   const char *message, ...)
{
    va_list args;
    (void)env;
    fprintf(stderr, "[%s status %d %s] ", name, status, category ? category : "");
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static void *handle;
static void *function(const char *name)
{
    void *f = dlsym(handle, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call)                                                   \
    do {                                                              \
        int status_ = (call);                                         \
        if (status_ != 0) {                                           \
            fprintf(stderr, "%s returned status %d\n", #call, status_); \
            return 1;                                                 \
        }                                                             \
    } while (0)

static int finite_outputs(int (*get)(Component, const unsigned *, size_t, double *),
                          Component c, const unsigned *vr, size_t n, double *values,
                          const char *when)
{
    CHECK(get(c, vr, n, values));
    for (size_t k = 0; k < n; k++) {
        if (!isfinite(values[k])) {
            fprintf(stderr, "output vr %u is %g %s\n", vr[k], values[k], when);
            return 1;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: fmi_host DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE [i:VR|o:VR]...\n");
        return 2;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    unsigned inputs[1000], outputs[1000];
    size_t n_in = 0, n_out = 0;
    for (int k = 6; k < argc && n_in < 1000 && n_out < 1000; k++) {
        unsigned vr = (unsigned)strtoul(argv[k] + 2, NULL, 10);
        if (argv[k][0] == 'i') inputs[n_in++] = vr;
        else outputs[n_out++] = vr;
    }
    double zeros[1000] = {0}, values[1000];

    handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    Component (*instantiate)(const char *, int, const char *, const char *, const Callbacks *,
                             int, int) = function("fmi2Instantiate");
    int (*setup)(Component, int, double, double, int, double) = function("fmi2SetupExperiment");
    int (*enter)(Component) = function("fmi2EnterInitializationMode");
    int (*exit_init)(Component) = function("fmi2ExitInitializationMode");
    int (*set_real)(Component, const unsigned *, size_t, const double *) = function("fmi2SetReal");
    int (*get_real)(Component, const unsigned *, size_t, double *) = function("fmi2GetReal");
    int (*do_step)(Component, double, double, int) = function("fmi2DoStep");
    int (*terminate)(Component) = function("fmi2Terminate");
    void (*free_instance)(Component) = function("fmi2FreeInstance");

    Callbacks callbacks = {logger, calloc, free, NULL, NULL};
    Component c = instantiate(argv[2], 1, argv[3], uri, &callbacks, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(setup(c, 0, 0.0, 0.0, 1, steps * h));
    CHECK(enter(c));
    if (n_in) CHECK(set_real(c, inputs, n_in, zeros));
    CHECK(exit_init(c));
    if (finite_outputs(get_real, c, outputs, n_out, values, "after initialisation")) return 1;
    for (int i = 0; i < steps; i++) {
        if (n_in) CHECK(set_real(c, inputs, n_in, zeros));
        CHECK(do_step(c, i * h, h, 1));
        if (finite_outputs(get_real, c, outputs, n_out, values, "after a step")) return 1;
    }
    CHECK(terminate(c));
    free_instance(c);
    for (size_t k = 0; k < n_out; k++) printf("%u %.17g\n", outputs[k], values[k]);
    return 0;
}
