/*
 * shakefmu FMU launcher: the FMU's Linux binary, in front of pythonfmu's wrapper.
 *
 * pythonfmu's wrapper library needs the Python C API but is not linked against libpython, so a
 * plain C FMI host fails to load it ("undefined symbol: _Py_NoneStruct"), and it takes the GIL with
 * PyGILState_Ensure/Release around every call, which on a thread without a Python thread state
 * creates and destroys one each time (tens of microseconds a call).
 *
 * This library exports the 34 fmi2 functions and, on the first call:
 *   1. if no Python runtime is in the process yet (a C host), loads the libpython named in
 *      resources/launcher.txt with RTLD_GLOBAL (so numpy's extension modules resolve too),
 *      initializes it with that file's home and module path, and releases the GIL;
 *      inside a Python host (fmpy, a Python program) it uses the host's interpreter as it is;
 *   2. loads pythonfmu's wrapper, <name>_pythonfmu.so beside this file, and forwards every call.
 * Each host thread that calls in without a Python thread state gets one kept for it, so the
 * wrapper's GIL handling is an uncontended lock, not a thread-state construction.
 *
 * resources/launcher.txt (written at build time, key=value per line):
 *   libpython=/abs/path/libpython3.X.so.1.0
 *   home=/prefix/of/that/python           (its standard library)
 *   path=/dir/with/numpy/and/scipy         (zero or more lines, prepended to sys.path)
 */
#define _GNU_SOURCE
#include <Python.h>
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status;
typedef int fmi2Type;
typedef int fmi2StatusKind;
#define fmi2Error 3

#define EXPORT __attribute__((visibility("default")))

static pthread_once_t once = PTHREAD_ONCE_INIT;
static int ready = 0;
static char failure[1024] = "";

/* the Python C API, resolved at run time: this library is not linked against libpython */
static int (*p_Py_IsInitialized)(void);
static PyGILState_STATE (*p_PyGILState_Ensure)(void);
static PyThreadState *(*p_PyGILState_GetThisThreadState)(void);
static PyThreadState *(*p_PyEval_SaveThread)(void);

#define FMI_FUNCTIONS(X) \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat)) \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_on, fmi2Real t1), (c, tol_on, tol, t0, stop_on, t1)) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2Terminate, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2Reset, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v)) \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s)) \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s)) \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s)) \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n)) \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n)) \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (c, b, n, s)) \
    X(fmi2Status, fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]), (c, u, nu, z, nz, dv, dz)) \
    X(fmi2Status, fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]), (c, vr, n, o, v)) \
    X(fmi2Status, fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]), (c, vr, n, o, v)) \
    X(fmi2Status, fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noprior), (c, t, h, noprior)) \
    X(fmi2Status, fmi2CancelStep, (fmi2Component c), (c)) \
    X(fmi2Status, fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (c, k, v)) \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (c, k, v)) \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), (c, k, v)) \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v), (c, k, v)) \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), (c, k, v))

#define DECLARE(ret, name, params, args) static ret (*p_##name) params;
FMI_FUNCTIONS(DECLARE)
static const char *(*p_fmi2GetTypesPlatform)(void);
static const char *(*p_fmi2GetVersion)(void);
static fmi2Component (*p_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const void *, fmi2Boolean,
                                          fmi2Boolean);
static void (*p_fmi2FreeInstance)(fmi2Component);

static void (*p_finalize)(void);
static void release_wrapper(void) { p_finalize(); }

static void fail(const char *what, const char *detail)
{
    snprintf(failure, sizeof failure, "shakefmu launcher: %s%s%s", what, detail ? ": " : "", detail ? detail : "");
    fprintf(stderr, "%s\n", failure);
}

static char *trim(char *s)
{
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ')) s[--n] = '\0';
    return s;
}

/* Start the Python runtime named in launcher.txt (only when the host has none). */
static int start_python(const char *config_file)
{
    FILE *f = fopen(config_file, "r");
    if (!f) { fail("cannot read", config_file); return 0; }
    char line[4096], lib[4096] = "", home[4096] = "";
    char paths[16][4096];
    int np = 0;
    while (fgets(line, sizeof line, f)) {
        trim(line);
        if (!strncmp(line, "libpython=", 10)) snprintf(lib, sizeof lib, "%s", line + 10);
        else if (!strncmp(line, "home=", 5)) snprintf(home, sizeof home, "%s", line + 5);
        else if (!strncmp(line, "path=", 5) && np < 16) snprintf(paths[np++], sizeof paths[0], "%s", line + 5);
    }
    fclose(f);
    if (!dlopen(lib, RTLD_NOW | RTLD_GLOBAL)) { fail("cannot load libpython", dlerror()); return 0; }
    p_Py_IsInitialized = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    p_PyEval_SaveThread = dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!p_Py_IsInitialized || !p_PyEval_SaveThread) { fail("not a libpython", lib); return 0; }
    if (p_Py_IsInitialized()) return 1;
    void (*cfg_init)(PyConfig *) = dlsym(RTLD_DEFAULT, "PyConfig_InitPythonConfig");
    PyStatus (*set_str)(PyConfig *, wchar_t **, const char *) = dlsym(RTLD_DEFAULT, "PyConfig_SetBytesString");
    PyStatus (*init)(const PyConfig *) = dlsym(RTLD_DEFAULT, "Py_InitializeFromConfig");
    void (*cfg_clear)(PyConfig *) = dlsym(RTLD_DEFAULT, "PyConfig_Clear");
    int (*is_exc)(PyStatus) = dlsym(RTLD_DEFAULT, "PyStatus_Exception");
    int (*run)(const char *) = dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
    if (!cfg_init || !set_str || !init || !cfg_clear || !is_exc || !run) {
        fail("libpython lacks the PyConfig API (Python >= 3.8 is needed)", lib);
        return 0;
    }
    PyConfig config;
    cfg_init(&config);
    config.install_signal_handlers = 0; /* the host owns the signals */
    if (home[0] && is_exc(set_str(&config, &config.home, home))) { fail("bad Python home", home); return 0; }
    if (is_exc(set_str(&config, &config.program_name, "shakefmu-fmu"))) { fail("bad program name", NULL); return 0; }
    PyStatus st = init(&config);
    cfg_clear(&config);
    if (is_exc(st)) { fail("Python did not start", st.err_msg); return 0; }
    for (int i = np - 1; i >= 0; --i) {
        char code[4400];
        snprintf(code, sizeof code, "import sys; sys.path.insert(0, %s%s%s)", "r'''", paths[i], "'''");
        run(code);
    }
    p_PyEval_SaveThread(); /* give the GIL back: every call takes it as it needs */
    return 1;
}

static void load(void)
{
    Dl_info me;
    if (!dladdr((void *)&load, &me) || !me.dli_fname) { fail("cannot find its own file", NULL); return; }
    char dir[4096], base[4096], path[8320];
    snprintf(dir, sizeof dir, "%s", me.dli_fname);
    char *slash = strrchr(dir, '/');
    snprintf(base, sizeof base, "%s", slash ? slash + 1 : dir);
    if (slash) *slash = '\0'; else snprintf(dir, sizeof dir, ".");
    char *dot = strrchr(base, '.');
    if (dot) *dot = '\0';

    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) { /* a C host: no Python in the process yet */
        snprintf(path, sizeof path, "%s/../../resources/launcher.txt", dir);
        if (!start_python(path)) return;
    }
    p_Py_IsInitialized = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    p_PyGILState_Ensure = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    p_PyGILState_GetThisThreadState = dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
    p_PyEval_SaveThread = dlsym(RTLD_DEFAULT, "PyEval_SaveThread");

    snprintf(path, sizeof path, "%s/%s_pythonfmu.so", dir, base);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) { fail("cannot load pythonfmu's wrapper", dlerror()); return; }
    /* pythonfmu's wrapper releases its interpreter bookkeeping (a global shared_ptr) from a library
     * destructor that runs after that global was destroyed, a use-after-free that corrupts the heap
     * at exit. Released from here first, while it is alive: this handler, registered after the
     * wrapper's globals, runs before their destructors (at exit, or when the host unloads this). */
    p_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    if (p_finalize) atexit(release_wrapper);
#define RESOLVE(ret, name, params, args) \
    if (!(p_##name = (ret(*) params)dlsym(h, #name))) { fail("wrapper lacks", #name); return; }
    FMI_FUNCTIONS(RESOLVE)
    p_fmi2GetTypesPlatform = (const char *(*)(void))dlsym(h, "fmi2GetTypesPlatform");
    p_fmi2GetVersion = (const char *(*)(void))dlsym(h, "fmi2GetVersion");
    p_fmi2Instantiate = dlsym(h, "fmi2Instantiate");
    p_fmi2FreeInstance = dlsym(h, "fmi2FreeInstance");
    if (!p_fmi2GetTypesPlatform || !p_fmi2GetVersion || !p_fmi2Instantiate || !p_fmi2FreeInstance) {
        fail("wrapper lacks the fmi2 lifecycle functions", path);
        return;
    }
    ready = 1;
}

/* A Python thread state kept for each calling thread that has none (released, not destroyed). */
static __thread int thread_has_state = 0;

static int enter(void)
{
    pthread_once(&once, load);
    if (!ready) return 0;
    if (!thread_has_state) {
        if (p_PyGILState_GetThisThreadState && !p_PyGILState_GetThisThreadState()) {
            p_PyGILState_Ensure();
            p_PyEval_SaveThread();
        }
        thread_has_state = 1;
    }
    return 1;
}

#define FORWARD(ret, name, params, args) \
    EXPORT ret name params { return enter() ? p_##name args : fmi2Error; }
FMI_FUNCTIONS(FORWARD)

EXPORT const char *fmi2GetTypesPlatform(void) { return enter() ? p_fmi2GetTypesPlatform() : "default"; }
EXPORT const char *fmi2GetVersion(void) { return enter() ? p_fmi2GetVersion() : "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const void *callbacks, fmi2Boolean visible, fmi2Boolean logging)
{
    if (!enter()) return NULL; /* the reason is on stderr: the host's logger is not known yet */
    return p_fmi2Instantiate(name, type, guid, resources, callbacks, visible, logging);
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    if (enter()) p_fmi2FreeInstance(c);
}
