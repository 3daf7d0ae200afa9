/* A plain C FMI 2.0 co-simulation host for the tests: no Python anywhere in this program.
 *
 * c_host BINARY RESOURCES_URI GUID STEPS H INSTANCES CYCLES VR_IN=VALUE... -- VR_OUT...
 *   loads BINARY with dlopen, and CYCLES times: instantiates INSTANCES instances, initializes them,
 *   sets the inputs, runs STEPS steps of H seconds, prints the outputs of every instance
 *   ("out <cycle> <instance> <value> ..." with %.17g), frees them. Prints "us_per_step <x>" and
 *   "maxrss_kb <peak resident memory>". Every message the FMU logs goes to stderr ("log [name] status
 *   S category: text"); with C_HOST_LOGGING set, instances are created with loggingOn.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

typedef void *C;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *env;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    (void)env;
    fprintf(stderr, "log [%s] status %d %s: %s\n", name, status, cat, msg);
}

typedef C (*inst_t)(const char *, int, const char *, const char *, const Callbacks *, int, int);
typedef int (*setup_t)(C, int, double, double, int, double);
typedef int (*c_t)(C);
typedef int (*setr_t)(C, const unsigned *, size_t, const double *);
typedef int (*getr_t)(C, const unsigned *, size_t, double *);
typedef int (*step_t)(C, double, double, int);
typedef void (*free_t)(C);
#define LOAD(var, type, name) type var = (type)dlsym(lib, name); if (!var) { fprintf(stderr, "no %s\n", name); return 2; }

int main(int argc, char **argv)
{
    if (argc < 9) { fprintf(stderr, "usage: see the source\n"); return 2; }
    const char *bin = argv[1], *res = argv[2], *guid = argv[3];
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    int ninst = atoi(argv[6]), cycles = atoi(argv[7]);
    unsigned int in_vr[64], out_vr[64];
    double in_v[64], out_v[64];
    int nin = 0, nout = 0, outs = 0;
    for (int i = 8; i < argc; ++i) {
        if (!strcmp(argv[i], "--")) { outs = 1; continue; }
        if (outs) out_vr[nout++] = (unsigned)atoi(argv[i]);
        else { char *eq = strchr(argv[i], '='); in_vr[nin] = (unsigned)atoi(argv[i]); in_v[nin++] = atof(eq + 1); }
    }
    void *lib = dlopen(bin, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(inst, inst_t, "fmi2Instantiate")
    LOAD(setup, setup_t, "fmi2SetupExperiment")
    LOAD(enter, c_t, "fmi2EnterInitializationMode")
    LOAD(exit_, c_t, "fmi2ExitInitializationMode")
    LOAD(set, setr_t, "fmi2SetReal")
    LOAD(get, getr_t, "fmi2GetReal")
    LOAD(step, step_t, "fmi2DoStep")
    LOAD(term, c_t, "fmi2Terminate")
    LOAD(freei, free_t, "fmi2FreeInstance")
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    double total_ns = 0.0;
    long total_steps = 0;
    for (int k = 0; k < cycles; ++k) {
        C c[16];
        for (int j = 0; j < ninst; ++j) {
            char name[32];
            snprintf(name, sizeof name, "i%d", j);
            c[j] = inst(name, 1, guid, res, &cb, 0, getenv("C_HOST_LOGGING") != NULL);
            if (!c[j]) { fprintf(stderr, "instantiate failed (cycle %d)\n", k); return 4; }
            if (setup(c[j], 0, 0.0, 0.0, 0, 0.0) > 1 || enter(c[j]) > 1 || exit_(c[j]) > 1) {
                fprintf(stderr, "initialization failed\n"); return 5;
            }
        }
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (long n = 0; n < steps; ++n)
            for (int j = 0; j < ninst; ++j) {
                if (nin && set(c[j], in_vr, nin, in_v) > 1) { fprintf(stderr, "set failed\n"); return 6; }
                if (step(c[j], n * h, h, 1) > 1) { fprintf(stderr, "step failed at %ld\n", n); return 7; }
                if (nout && get(c[j], out_vr, nout, out_v) > 1) { fprintf(stderr, "get failed\n"); return 8; }
            }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        total_ns += (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
        total_steps += steps * ninst;
        for (int j = 0; j < ninst; ++j) {
            if (nout && get(c[j], out_vr, nout, out_v) > 1) return 8;
            printf("out %d %d", k, j);
            for (int i = 0; i < nout; ++i) printf(" %.17g", out_v[i]);
            printf("\n");
            term(c[j]);
            freei(c[j]);
        }
    }
    if (total_steps) printf("us_per_step %.3f\n", total_ns / 1e3 / total_steps);
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    printf("maxrss_kb %ld\n", ru.ru_maxrss);
    return 0;
}
