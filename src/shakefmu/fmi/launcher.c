/*
 * shakefmu FMU launcher: the FMU's Linux binary, in front of pythonfmu's wrapper.
 *
 * pythonfmu's wrapper library needs the Python C API but is not linked against libpython, so a
 * plain C FMI host fails to load it ("undefined symbol: _Py_NoneStruct"), and it takes the GIL with
 * PyGILState_Ensure/Release around every call, which on a thread without a Python thread state
 * creates and destroys one each time (tens of microseconds a call).
 *
 * This library exports the fmi2 functions and, on the first call:
 *   1. inside a Python host (fmpy, PyFMI, libcosimpy, a Python program) uses the host's interpreter;
 *      in a C host it finds a Python runtime, in this order:
 *        a. $SHAKEFMU_PYTHON: a python executable, or a libpython*.so (then its standard library
 *           is looked for above it, and PYTHONPATH must reach numpy/scipy if they are elsewhere);
 *           when set, it is the only candidate;
 *        b. the Python the FMU was built with (resources/launcher.txt, "python=..."), if it exists;
 *        c. python3 on PATH;
 *      each executable is asked (a child process) for its version (>= 3.10), its shared libpython
 *      and module path, and whether numpy and scipy are there; the first that has all is loaded
 *      with RTLD_GLOBAL (so numpy's extension modules resolve too) and started with that home and
 *      module path, without signal handlers; then the GIL is released;
 *   2. loads pythonfmu's wrapper, <name>_pythonfmu.so beside this file, and forwards every call.
 * Which runtime was taken, or every candidate tried and what it lacked, is reported through the
 * logger the importer passes to fmi2Instantiate (and to stderr when it fails).
 *
 * Only the stable C API is used, resolved at run time (no Python.h): the launcher is not tied to
 * the Python version it was compiled with.
 *
 * Each instance's calls are forwarded with a logger of the launcher's in front of the importer's:
 * a call returns at least the worst status its instance logged during it (pythonfmu can return
 * only ok or discard from Python; an error it logs is returned as fmi2Error).
 *
 * Each host thread that calls in without a Python thread state gets one kept for it, so the
 * wrapper's GIL handling is an uncontended lock, not a thread-state construction.
 *
 * Once initialized, a shakefmu adapter's step takes one call into Python instead of three:
 * fmi2SetReal of inputs is held here until the next call, fmi2DoStep passes the held inputs, steps,
 * and reads back the outputs the host read after the previous step (ShakeSlave.fast_step), and
 * the host's fmi2GetReal of those outputs is answered from that copy. Any other call first passes
 * the held inputs on and forgets the copy, so the adapter sees the same calls in the same order.
 * pythonfmu's wrapper spends 2-4 us a call building lists, looking methods up by name and polling
 * the log queue; SHAKEFMU_FMI_FAST=0 forwards every call to it instead.
 *
 * An adapter whose step is a compiled kernel (ShakeSlave.compiled_step) takes none: its inputs,
 * outputs and state live in one array of doubles, fmi2SetReal and fmi2GetReal of those variables
 * write and read it, and fmi2DoStep calls the kernel's C entry on it without the GIL. A step whose
 * kernel returns flags (a warning to log, a refused step) is handed to the adapter
 * (ShakeSlave.compiled_event), which says what its Python step would have said.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

extern char **environ;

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
#define fmi2OK 0
#define fmi2Discard 2
#define fmi2Error 3
#define fmi2LastSuccessfulTime 2

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define MIN_MINOR 10 /* CPython 3.10 or newer */

static pthread_once_t once = PTHREAD_ONCE_INIT;
static int ready = 0;
static char report[8192] = "";  /* which runtime was taken, or why none was */

/* the Python C API, resolved at run time: this library is not linked against libpython */
typedef int PyGILState_STATE;
static int (*p_Py_IsInitialized)(void);
static PyGILState_STATE (*p_PyGILState_Ensure)(void);
static void *(*p_PyGILState_GetThisThreadState)(void);
static void *(*p_PyEval_SaveThread)(void);

/* ... and those of the one-call step (optional: without them every call goes to pythonfmu's wrapper) */
typedef void PyObject;
static void (*p_PyGILState_Release)(PyGILState_STATE);
static PyObject *(*p_PyImport_ImportModule)(const char *);
static PyObject *(*p_PyObject_GetAttrString)(PyObject *, const char *);
static PyObject *(*p_PyObject_CallObject)(PyObject *, PyObject *);
static PyObject *(*p_PyObject_Str)(PyObject *);
static PyObject *(*p_PyTuple_New)(ptrdiff_t);
static int (*p_PyTuple_SetItem)(PyObject *, ptrdiff_t, PyObject *);
static PyObject *(*p_PyList_New)(ptrdiff_t);
static int (*p_PyList_SetItem)(PyObject *, ptrdiff_t, PyObject *);
static PyObject *(*p_PyList_GetItem)(PyObject *, ptrdiff_t);
static ptrdiff_t (*p_PyList_Size)(PyObject *);
static PyObject *(*p_PyFloat_FromDouble)(double);
static double (*p_PyFloat_AsDouble)(PyObject *);
static PyObject *(*p_PyLong_FromUnsignedLong)(unsigned long);
static void *(*p_PyLong_AsVoidPtr)(PyObject *);
static long (*p_PyLong_AsLong)(PyObject *);
static const char *(*p_PyUnicode_AsUTF8)(PyObject *);
static PyObject *(*p_PyErr_Occurred)(void);
static void (*p_PyErr_Fetch)(PyObject **, PyObject **, PyObject **);
static void (*p_PyErr_Clear)(void);
static void (*p_Py_IncRef)(PyObject *);
static void (*p_Py_DecRef)(PyObject *);
static PyObject *p_None;
static int fast_api = 0;

static void say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void say(const char *fmt, ...)
{
    size_t n = strlen(report);
    if (n >= sizeof report - 1) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(report + n, sizeof report - n, fmt, ap);
    va_end(ap);
}

/* -- finding a Python runtime ----------------------------------------------------------------- */

/* What a candidate executable says of itself (one key=value per line). */
static const char PROBE[] =
    "import os, sys, sysconfig, importlib.util as u\n"
    "print('version=%d.%d.%d' % sys.version_info[:3])\n"
    "lib = sysconfig.get_config_var('INSTSONAME') or sysconfig.get_config_var('LDLIBRARY') or ''\n"
    "print('shared=%s' % (sysconfig.get_config_var('Py_ENABLE_SHARED') or 0))\n"
    "print('libpython=' + os.path.join(sysconfig.get_config_var('LIBDIR') or '', lib))\n"
    "home = sys.base_prefix\n"
    "print('home=' + (home if sys.base_exec_prefix == home else home + ':' + sys.base_exec_prefix))\n"
    "print('executable=' + sys.executable)\n"
    "[print('missing=' + m) for m in ('numpy', 'scipy') if u.find_spec(m) is None]\n"
    "[print('path=' + p) for p in sys.path]\n";

#define MAXPATHS 64
typedef struct {
    char exe[PATH_MAX];
    char libpython[PATH_MAX];
    char home[2 * PATH_MAX + 2];
    char version[32];
    int npaths;
    char *paths[MAXPATHS];
} Runtime;

static void runtime_clear(Runtime *r)
{
    for (int i = 0; i < r->npaths; ++i) free(r->paths[i]);
    memset(r, 0, sizeof *r);
}

/* Run `exe -c PROBE`; fill r and return 1 if the runtime is usable, else 0 with the reason in why. */
static int probe(const char *exe, Runtime *r, char *why, size_t nwhy)
{
    int fd[2];
    if (pipe(fd)) { snprintf(why, nwhy, "cannot make a pipe: %s", strerror(errno)); return 0; }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    posix_spawn_file_actions_addclose(&fa, fd[1]);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", 0, 0);
    char *argv[] = {(char *)exe, "-c", (char *)PROBE, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, exe, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc) { close(fd[0]); snprintf(why, nwhy, "cannot run it: %s", strerror(rc)); return 0; }
    FILE *f = fdopen(fd[0], "r");
    char line[PATH_MAX + 32];
    int shared = 0;
    char missing[64] = "";
    memset(r, 0, sizeof *r);
    snprintf(r->exe, sizeof r->exe, "%s", exe);
    while (f && fgets(line, sizeof line, f)) {
        size_t n = strlen(line);
        while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = '\0';
        if (!strncmp(line, "version=", 8)) snprintf(r->version, sizeof r->version, "%s", line + 8);
        else if (!strncmp(line, "shared=", 7)) shared = atoi(line + 7);
        else if (!strncmp(line, "libpython=", 10)) snprintf(r->libpython, sizeof r->libpython, "%s", line + 10);
        else if (!strncmp(line, "home=", 5)) snprintf(r->home, sizeof r->home, "%s", line + 5);
        else if (!strncmp(line, "executable=", 11) && line[11]) snprintf(r->exe, sizeof r->exe, "%s", line + 11);
        else if (!strncmp(line, "missing=", 8)) {
            size_t m = strlen(missing);
            snprintf(missing + m, sizeof missing - m, "%s%s", m ? " and " : "", line + 8);
        } else if (!strncmp(line, "path=", 5) && r->npaths < MAXPATHS) r->paths[r->npaths++] = strdup(line + 5);
    }
    if (f) fclose(f); else close(fd[0]);
    int st = 0;
    while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {}
    int major = 0, minor = 0;
    if (!r->version[0] || !WIFEXITED(st) || WEXITSTATUS(st)) {
        snprintf(why, nwhy, "it did not answer as a CPython does (exit status %d)", WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    } else if (sscanf(r->version, "%d.%d", &major, &minor) != 2 || major != 3 || minor < MIN_MINOR) {
        snprintf(why, nwhy, "Python %s (3.%d or newer is needed)", r->version, MIN_MINOR);
    } else if (!shared) {
        snprintf(why, nwhy, "Python %s has no shared libpython (built without --enable-shared)", r->version);
    } else if (access(r->libpython, R_OK)) {
        snprintf(why, nwhy, "Python %s: its libpython %s is not there", r->version, r->libpython);
    } else if (missing[0]) {
        snprintf(why, nwhy, "Python %s lacks %s", r->version, missing);
    } else {
        return 1;
    }
    runtime_clear(r);
    return 0;
}

/* python3 on PATH, as a path (empty if none). */
static void which_python3(char *out, size_t n)
{
    out[0] = '\0';
    const char *path = getenv("PATH");
    if (!path) return;
    char *copy = strdup(path), *save = NULL;
    for (char *d = strtok_r(copy, ":", &save); d; d = strtok_r(NULL, ":", &save)) {
        char p[PATH_MAX];
        snprintf(p, sizeof p, "%s/python3", *d ? d : ".");
        if (!access(p, X_OK)) { snprintf(out, n, "%s", p); break; }
    }
    free(copy);
}

static int is_libpython(const char *p)
{
    const char *base = strrchr(p, '/');
    base = base ? base + 1 : p;
    return !strncmp(base, "libpython", 9) || strstr(base, ".so") != NULL;
}

/* The standard library's prefix above a libpython: the first <d>/lib/python3.X/os.py up the tree. */
static int home_of_libpython(const char *lib, const char *version, char *home, size_t n)
{
    int major = 0, minor = 0;
    if (sscanf(version, "%d.%d", &major, &minor) != 2) return 0;
    char d[PATH_MAX];
    if (!realpath(lib, d)) snprintf(d, sizeof d, "%s", lib);
    for (int up = 0; up < 5; ++up) {
        char *slash = strrchr(d, '/');
        if (!slash) return 0;
        *slash = '\0';
        char os_py[PATH_MAX + 64];
        snprintf(os_py, sizeof os_py, "%s/lib/python%d.%d/os.py", d[0] ? d : "", major, minor);
        if (!access(os_py, R_OK)) { snprintf(home, n, "%s", d[0] ? d : "/"); return 1; }
    }
    return 0;
}

static int resolve_api(void)
{
    p_Py_IsInitialized = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    p_PyEval_SaveThread = dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    p_PyGILState_Ensure = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    p_PyGILState_GetThisThreadState = dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
    return p_Py_IsInitialized && p_PyEval_SaveThread && p_PyGILState_Ensure && p_PyGILState_GetThisThreadState;
}

static void resolve_fast_api(void)
{
#define SYM(name) (*(void **)&p_##name = dlsym(RTLD_DEFAULT, #name))
    fast_api = SYM(PyGILState_Release) && SYM(PyImport_ImportModule) && SYM(PyObject_GetAttrString) &&
               SYM(PyObject_CallObject) && SYM(PyObject_Str) && SYM(PyTuple_New) && SYM(PyTuple_SetItem) &&
               SYM(PyList_New) && SYM(PyList_SetItem) && SYM(PyList_GetItem) && SYM(PyList_Size) &&
               SYM(PyFloat_FromDouble) && SYM(PyFloat_AsDouble) && SYM(PyLong_FromUnsignedLong) && SYM(PyLong_AsVoidPtr) &&
               SYM(PyLong_AsLong) && SYM(PyUnicode_AsUTF8) && SYM(PyErr_Occurred) && SYM(PyErr_Fetch) &&
               SYM(PyErr_Clear) && SYM(Py_IncRef) && SYM(Py_DecRef) && (p_None = dlsym(RTLD_DEFAULT, "_Py_NoneStruct"));
#undef SYM
}

/* A Python string literal of any text: its UTF-8 bytes in hex. */
static void py_literal(char *out, size_t n, const char *s)
{
    size_t k = (size_t)snprintf(out, n, "bytes.fromhex('");
    for (const unsigned char *c = (const unsigned char *)s; *c && k + 3 < n; ++c) k += (size_t)snprintf(out + k, n - k, "%02x", *c);
    snprintf(out + k, n > k ? n - k : 0, "').decode('utf-8', 'surrogateescape')");
}

/* Load and start the runtime r (r->exe may be empty: a bare libpython). */
static int start(Runtime *r)
{
    if (!dlopen(r->libpython, RTLD_NOW | RTLD_GLOBAL)) {
        say("cannot load %s: %s", r->libpython, dlerror());
        return 0;
    }
    if (!resolve_api()) { say("%s is not a libpython", r->libpython); return 0; }
    if (p_Py_IsInitialized()) return 1;
    const char *(*get_version)(void) = dlsym(RTLD_DEFAULT, "Py_GetVersion");
    wchar_t *(*decode)(const char *, size_t *) = dlsym(RTLD_DEFAULT, "Py_DecodeLocale");
    void (*set_home)(const wchar_t *) = dlsym(RTLD_DEFAULT, "Py_SetPythonHome");
    void (*set_program)(const wchar_t *) = dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    void (*init)(int) = dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    int (*run)(const char *) = dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
    if (!init || !run || !decode) { say("%s lacks Py_InitializeEx / PyRun_SimpleString", r->libpython); return 0; }
    if (!r->version[0] && get_version) sscanf(get_version(), "%31s", r->version);
    if (!r->home[0] && !home_of_libpython(r->libpython, r->version, r->home, sizeof r->home)) {
        say("cannot find the standard library (lib/python%s/os.py) above %s", r->version, r->libpython);
        return 0;
    }
    /* decoded strings stay alive: Python keeps the pointers until it finalizes */
    int env_home = 0;
    if (set_home) set_home(decode(r->home, NULL));
    else { setenv("PYTHONHOME", r->home, 1); env_home = 1; } /* once the setters are gone */
    if (set_program && r->exe[0]) set_program(decode(r->exe, NULL));
    init(0); /* no signal handlers: the host owns the signals */
    if (env_home) unsetenv("PYTHONHOME");
    if (r->npaths) {
        size_t cap = 64;
        for (int i = 0; i < r->npaths; ++i) cap += 2 * strlen(r->paths[i]) + 64;
        char *code = malloc(cap), lit[2 * PATH_MAX + 64];
        size_t k = (size_t)snprintf(code, cap, "import sys\nsys.path[:] = [");
        for (int i = 0; i < r->npaths; ++i) {
            py_literal(lit, sizeof lit, r->paths[i]);
            k += (size_t)snprintf(code + k, cap - k, "%s, ", lit);
        }
        snprintf(code + k, cap - k, "]\n");
        int bad = run(code);
        free(code);
        if (bad) { say("could not set the module path of Python %s", r->version); return 0; }
    }
    if (run("import importlib.util as _u\n"
            "if _u.find_spec('numpy') is None or _u.find_spec('scipy') is None:\n"
            "    raise ImportError('numpy and scipy are needed')\n")) {
        say("Python %s (%s) started but finds no numpy or scipy (set PYTHONPATH to where they are)", r->version,
            r->libpython);
        return 0;
    }
    p_PyEval_SaveThread(); /* give the GIL back: every call takes it as it needs */
    return 1;
}

/* Find, check and start a Python runtime in a C host. */
static int start_python(const char *config_file)
{
    char built[PATH_MAX] = "", why[1024], onpath[PATH_MAX];
    FILE *f = fopen(config_file, "r");
    if (f) {
        char line[PATH_MAX + 16];
        while (fgets(line, sizeof line, f)) {
            size_t n = strlen(line);
            while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = '\0';
            if (!strncmp(line, "python=", 7)) snprintf(built, sizeof built, "%s", line + 7);
        }
        fclose(f);
    }
    Runtime r;
    memset(&r, 0, sizeof r);
    const char *env = getenv("SHAKEFMU_PYTHON");
    if (env && env[0]) {
        if (is_libpython(env)) {
            snprintf(r.libpython, sizeof r.libpython, "%s", env);
            if (access(env, R_OK)) { say("no Python runtime: SHAKEFMU_PYTHON=%s: no such file", env); return 0; }
            if (start(&r)) {
                say("Python runtime: %s (SHAKEFMU_PYTHON), home %s", env, r.home);
                return 1;
            }
            return 0;
        }
        if (!probe(env, &r, why, sizeof why)) {
            say("no Python runtime: SHAKEFMU_PYTHON=%s: %s", env, why);
            return 0;
        }
        int ok = start(&r);
        if (ok) say("Python runtime: %s %s (SHAKEFMU_PYTHON), %s", r.exe, r.version, r.libpython);
        runtime_clear(&r);
        return ok;
    }
    const char *cands[2] = {built, onpath};
    const char *labels[2] = {"the Python the FMU was built with", "python3 on PATH"};
    which_python3(onpath, sizeof onpath);
    char tried[4096] = "";
    for (int i = 0; i < 2; ++i) {
        size_t t = strlen(tried);
        if (!cands[i][0]) {
            snprintf(tried + t, sizeof tried - t, "; %s: %s", labels[i], i ? "none found" : "not recorded");
            continue;
        }
        if (access(cands[i], X_OK)) {
            snprintf(tried + t, sizeof tried - t, "; %s (%s): not on this machine", labels[i], cands[i]);
            continue;
        }
        if (!probe(cands[i], &r, why, sizeof why)) {
            snprintf(tried + t, sizeof tried - t, "; %s (%s): %s", labels[i], cands[i], why);
            continue;
        }
        int ok = start(&r);
        if (ok) say("Python runtime: %s %s (%s), %s%s", r.exe, r.version, labels[i], r.libpython, tried);
        runtime_clear(&r);
        return ok;
    }
    say("no usable Python runtime (CPython >= 3.%d with a shared libpython, numpy and scipy; set SHAKEFMU_PYTHON to "
        "one)%s", MIN_MINOR, tried);
    return 0;
}

/* -- pythonfmu's wrapper ------------------------------------------------------------------------ */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host, mine;
    fmi2Status worst; /* the worst status logged during the current call */
    /* the one-call step (see the top of this file) */
    PyObject *step, *queue;       /* the adapter's fast_step and its log queue; NULL: none */
    unsigned char *is_input;      /* by value reference: a Real input, which may be held */
    size_t n_is_input;
    int running;                  /* initialized and not terminated: inputs may be held */
    fmi2ValueReference *held_vr;  /* inputs set since the last call into Python */
    fmi2Real *held_v;
    size_t n_held, cap_held;
    PyObject *held_list;          /* the held value references of the last step, as a list ... */
    fmi2ValueReference *last_vr;  /* ... and as they were */
    size_t n_last, cap_last;
    fmi2ValueReference *plan_vr;  /* what the host read after the last step, read after the next */
    size_t n_plan;
    PyObject *plan_list;
    fmi2Real *copy;               /* plan_vr's values after the last step ... */
    int copy_ok;                  /* ... valid until any call but fmi2GetReal */
    int learn;                    /* the next fmi2GetReal sets the plan */
    int stepped;                  /* a step went through fast_step: last_time is the wrapper's */
    fmi2Real last_time;
    /* the compiled step (see the top of this file); kfn NULL: none */
    PyObject *kquery, *kevent;    /* the adapter's compiled_step and compiled_event */
    int32_t (*kfn)(double, double, double *, int64_t);
    int32_t (*kout)(double, double, double *, int64_t); /* the fed-through outputs after new inputs */
    int kdirty;                   /* inputs written since the outputs were last brought up to date */
    double *kio;                  /* the adapter's array (kept alive by the adapter) */
    int64_t kn;
    int64_t *kslot;               /* by value reference: its slot in kio, or -1 */
    unsigned char *kinput;        /* by value reference: a Real input (settable) */
    size_t n_kslot;
} Instance;

#define FMI_FUNCTIONS(X) \
    X(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (on, n, cat)) \
    X(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_on, fmi2Real t1), (tol_on, tol, t0, stop_on, t1)) \
    X(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (vr, n, v)) \
    X(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (vr, n, v)) \
    X(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (vr, n, v)) \
    X(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (vr, n, v)) \
    X(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (vr, n, v)) \
    X(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (vr, n, v)) \
    X(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (s)) \
    X(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (s)) \
    X(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (s)) \
    X(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (s, n)) \
    X(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (s, b, n)) \
    X(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s), (b, n, s)) \
    X(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]), (u, nu, z, nz, dv, dz)) \
    X(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]), (vr, n, o, v)) \
    X(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]), (vr, n, o, v)) \
    X(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (k, v)) \
    X(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), (k, v)) \
    X(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v), (k, v)) \
    X(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), (k, v))
/* the calls answered on the way (the one-call step): declared and resolved as the others */
#define FMI_OWN(X) \
    X(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (vr, n, v)) \
    X(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (vr, n, v)) \
    X(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noprior), (t, h, noprior)) \
    X(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (k, v))
#define FMI_FUNCTIONS0(X) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2CancelStep)

#define DECLARE(name, params, args) static fmi2Status (*p_##name) params;
#define DECLARE0(name) static fmi2Status (*p_##name)(fmi2Component);
FMI_FUNCTIONS(DECLARE)
FMI_OWN(DECLARE)
FMI_FUNCTIONS0(DECLARE0)
static const char *(*p_fmi2GetTypesPlatform)(void);
static const char *(*p_fmi2GetVersion)(void);
static fmi2Component (*p_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                          fmi2Boolean, fmi2Boolean);
static void (*p_fmi2FreeInstance)(fmi2Component);

static void (*p_finalize)(void);
static void release_wrapper(void) { p_finalize(); }

static void load(void)
{
    Dl_info me;
    if (!dladdr((void *)&load, &me) || !me.dli_fname) { say("the FMU binary cannot find its own file"); return; }
    char dir[PATH_MAX], base[PATH_MAX], path[2 * PATH_MAX + 64];
    snprintf(dir, sizeof dir, "%s", me.dli_fname);
    char *slash = strrchr(dir, '/');
    snprintf(base, sizeof base, "%s", slash ? slash + 1 : dir);
    if (slash) *slash = '\0'; else snprintf(dir, sizeof dir, ".");
    char *dot = strrchr(base, '.');
    if (dot) *dot = '\0';

    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) { /* a Python host: its interpreter */
        const char *(*get_version)(void) = dlsym(RTLD_DEFAULT, "Py_GetVersion");
        char v[32] = "?";
        if (get_version) sscanf(get_version(), "%31s", v);
        say("Python runtime: the host's own (Python %s)", v);
    } else { /* a C host: no Python in the process yet */
        snprintf(path, sizeof path, "%s/../../resources/launcher.txt", dir);
        if (!start_python(path)) { fprintf(stderr, "shakefmu launcher: %s\n", report); return; }
    }
    if (!resolve_api()) { say("; the Python C API is incomplete in this process"); return; }
    resolve_fast_api();

    snprintf(path, sizeof path, "%s/%s_pythonfmu.so", dir, base);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) { say("; cannot load pythonfmu's wrapper: %s", dlerror()); return; }
    /* pythonfmu's wrapper releases its interpreter bookkeeping (a global shared_ptr) from a library
     * destructor that runs after that global was destroyed, a use-after-free that corrupts the heap
     * at exit. Released from here first, while it is alive: this handler, registered after the
     * wrapper's globals, runs before their destructors (at exit, or when the host unloads this). */
    p_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    if (p_finalize) atexit(release_wrapper);
#define RESOLVE(name, params, args) \
    if (!(p_##name = (fmi2Status(*) params)dlsym(h, #name))) { say("; wrapper lacks %s", #name); return; }
#define RESOLVE0(name) \
    if (!(p_##name = (fmi2Status(*)(fmi2Component))dlsym(h, #name))) { say("; wrapper lacks %s", #name); return; }
    FMI_FUNCTIONS(RESOLVE)
    FMI_OWN(RESOLVE)
    FMI_FUNCTIONS0(RESOLVE0)
    p_fmi2GetTypesPlatform = (const char *(*)(void))dlsym(h, "fmi2GetTypesPlatform");
    p_fmi2GetVersion = (const char *(*)(void))dlsym(h, "fmi2GetVersion");
    p_fmi2Instantiate = dlsym(h, "fmi2Instantiate");
    p_fmi2FreeInstance = dlsym(h, "fmi2FreeInstance");
    if (!p_fmi2GetTypesPlatform || !p_fmi2GetVersion || !p_fmi2Instantiate || !p_fmi2FreeInstance) {
        say("; wrapper lacks the fmi2 lifecycle functions (%s)", path);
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
        if (!p_PyGILState_GetThisThreadState()) {
            p_PyGILState_Ensure();
            p_PyEval_SaveThread();
        }
        thread_has_state = 1;
    }
    return 1;
}

/* Text to a host's logger, which takes it as a printf format: '%' escaped. */
static void log_to(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, const char *category,
                   const char *text)
{
    if (!cb || !cb->logger) return;
    char buf[sizeof report * 2];
    size_t k = 0;
    for (const char *m = text ? text : ""; *m && k + 2 < sizeof buf; ++m) {
        if (*m == '%') buf[k++] = '%';
        buf[k++] = *m;
    }
    buf[k] = '\0';
    cb->logger(cb->componentEnvironment, name, status, category, buf);
}

/* The importer's logger, behind one that notes the worst status of the call (pythonfmu passes its
 * text as the format, with no arguments). */
static void note(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...)
{
    Instance *I = env;
    if (status > I->worst) I->worst = status;
    log_to(&I->host, name, status, category, message);
}

static fmi2Status worse(fmi2Status a, fmi2Status b) { return a > b ? a : b; }
#define WORSE(a, b) worse(a, b)

/* -- the one-call step ------------------------------------------------------------------------ */

static void release(PyObject *o) { if (o) p_Py_DecRef(o); }

/* No compiled step (until the next fmi2ExitInitializationMode asks the adapter again). */
static void compiled_off(Instance *I)
{
    I->kfn = NULL;
    I->kout = NULL;
    I->kdirty = 0;
    I->kio = NULL;
    I->kn = 0;
    free(I->kslot);
    free(I->kinput);
    I->kslot = NULL;
    I->kinput = NULL;
    I->n_kslot = 0;
}

/* Ask the adapter for its compiled step, once it is initialized: None, or the list [entry address,
 * array address, length, outputs entry address or 0, (value reference, slot, is input) for each
 * variable]. */
static void compiled_on(Instance *I)
{
    compiled_off(I);
    if (!I->kquery) return;
    PyGILState_STATE g = p_PyGILState_Ensure();
    PyObject *r = p_PyObject_CallObject(I->kquery, NULL);
    ptrdiff_t n = r && r != p_None ? p_PyList_Size(r) : -1;
    if (n >= 4 && (n - 4) % 3 == 0) {
        void *fn = p_PyLong_AsVoidPtr(p_PyList_GetItem(r, 0));
        double *io = p_PyLong_AsVoidPtr(p_PyList_GetItem(r, 1));
        long len = p_PyLong_AsLong(p_PyList_GetItem(r, 2)), top = -1;
        PyObject *o = p_PyList_GetItem(r, 3);
        void *fout = o && p_PyLong_AsLong(o) ? p_PyLong_AsVoidPtr(o) : NULL;
        for (ptrdiff_t k = 4; k < n; k += 3) {
            long vr = p_PyLong_AsLong(p_PyList_GetItem(r, k));
            if (vr > top) top = vr;
        }
        if (fn && io && len > 0 && top >= 0 && !p_PyErr_Occurred() && (I->kslot = malloc((top + 1) * sizeof *I->kslot)) &&
            (I->kinput = calloc(top + 1, 1))) {
            I->n_kslot = (size_t)top + 1;
            for (long v = 0; v <= top; ++v) I->kslot[v] = -1;
            int ok = 1;
            for (ptrdiff_t k = 4; k < n; k += 3) {
                long vr = p_PyLong_AsLong(p_PyList_GetItem(r, k)), slot = p_PyLong_AsLong(p_PyList_GetItem(r, k + 1));
                if (vr < 0 || slot < 0 || slot >= len) ok = 0;
                else {
                    I->kslot[vr] = slot;
                    I->kinput[vr] = (unsigned char)(p_PyLong_AsLong(p_PyList_GetItem(r, k + 2)) != 0);
                }
            }
            if (ok && !p_PyErr_Occurred()) {
                *(void **)&I->kfn = fn;
                *(void **)&I->kout = fout;
                I->kio = io;
                I->kn = len;
            }
        }
    }
    if (!I->kfn) compiled_off(I);
    p_PyErr_Clear();
    release(r);
    p_PyGILState_Release(g);
}

/* Forget the adapter's calls (the Python objects, under the GIL) and what is held for them. */
static void fast_detach(Instance *I)
{
    if (I->step || I->queue || I->plan_list || I->held_list || I->kquery || I->kevent) {
        PyGILState_STATE g = p_PyGILState_Ensure();
        release(I->step);
        release(I->queue);
        release(I->plan_list);
        release(I->held_list);
        release(I->kquery);
        release(I->kevent);
        p_PyGILState_Release(g);
    }
    I->step = I->queue = I->plan_list = I->held_list = I->kquery = I->kevent = NULL;
    compiled_off(I);
    I->n_last = 0;
    free(I->is_input);
    I->is_input = NULL;
    I->n_is_input = 0;
    I->running = I->copy_ok = I->learn = 0;
    I->n_held = 0;
    I->n_plan = 0;
}

/* Take the adapter the wrapper's fmi2Instantiate (or fmi2Reset) has just constructed on this thread,
 * if it is a shakefmu adapter (shakefmu.fmi.runtime: _shakefmu_fmi_calls.take, fast_step). */
static void fast_attach(Instance *I)
{
    fast_detach(I);
    const char *off = getenv("SHAKEFMU_FMI_FAST");
    if (!fast_api || (off && strcmp(off, "0") == 0)) return;
    PyGILState_STATE g = p_PyGILState_Ensure();
    PyObject *mod = p_PyImport_ImportModule("_shakefmu_fmi_calls"), *take = NULL, *slave = NULL, *inputs = NULL;
    if (mod) take = p_PyObject_GetAttrString(mod, "take");
    if (take) slave = p_PyObject_CallObject(take, NULL);
    if (slave && slave != p_None) {
        I->step = p_PyObject_GetAttrString(slave, "fast_step");
        I->queue = p_PyObject_GetAttrString(slave, "log_queue");
        inputs = p_PyObject_GetAttrString(slave, "fast_inputs");
        I->kquery = p_PyObject_GetAttrString(slave, "compiled_step");
        I->kevent = I->kquery ? p_PyObject_GetAttrString(slave, "compiled_event") : NULL;
        if (!I->kevent) { release(I->kquery); I->kquery = NULL; }
    }
    ptrdiff_t n = inputs ? p_PyList_Size(inputs) : -1;
    long top = -1;
    for (ptrdiff_t k = 0; k < n; ++k) {
        long vr = p_PyLong_AsLong(p_PyList_GetItem(inputs, k));
        if (vr > top) top = vr;
    }
    int ok = I->step && I->queue && n >= 0 && p_PyList_Size(I->queue) >= 0 && !p_PyErr_Occurred();
    if (ok && (I->is_input = calloc((size_t)top + 2, 1))) {
        I->n_is_input = (size_t)top + 1;
        for (ptrdiff_t k = 0; k < n; ++k) I->is_input[p_PyLong_AsLong(p_PyList_GetItem(inputs, k))] = 1;
    } else {
        release(I->step);
        release(I->queue);
        release(I->kquery);
        release(I->kevent);
        I->step = I->queue = I->kquery = I->kevent = NULL;
    }
    p_PyErr_Clear();
    release(inputs);
    release(slave);
    release(take);
    release(mod);
    p_PyGILState_Release(g);
}

/* Pass the held inputs on (before any call but fmi2SetReal, fmi2DoStep and a copied fmi2GetReal). */
static fmi2Status flush(Instance *I)
{
    if (!I->n_held) return fmi2OK;
    size_t n = I->n_held;
    I->n_held = 0;
    return p_fmi2SetReal(I->inner, I->held_vr, n, I->held_v);
}

/* Before any other call: the held inputs passed on, the copy of the outputs forgotten. */
static fmi2Status settle(Instance *I)
{
    I->copy_ok = I->learn = 0;
    return flush(I);
}

static PyObject *vr_list(const fmi2ValueReference *vr, size_t n)
{
    PyObject *l = p_PyList_New((ptrdiff_t)n);
    for (size_t k = 0; l && k < n; ++k) p_PyList_SetItem(l, (ptrdiff_t)k, p_PyLong_FromUnsignedLong(vr[k]));
    return l;
}

#define FORWARD(name, params, args) \
    EXPORT fmi2Status name params \
    { \
        Instance *I = c; \
        if (!I || !enter()) return fmi2Error; \
        I->worst = fmi2OK; \
        fmi2Status st = settle(I); \
        st = WORSE(st, p_##name(I->inner, UNPACK args)); \
        return WORSE(st, I->worst); \
    }
#define UNPACK(...) __VA_ARGS__
#define FORWARD0(name) \
    EXPORT fmi2Status name(fmi2Component c) \
    { \
        Instance *I = c; \
        if (!I || !enter()) return fmi2Error; \
        I->worst = fmi2OK; \
        fmi2Status st = settle(I); \
        st = WORSE(st, p_##name(I->inner)); \
        after0(I, #name, st); \
        return WORSE(st, I->worst); \
    }

/* What a lifecycle call changes for the one-call step. */
static void after0(Instance *I, const char *name, fmi2Status st)
{
    if (strcmp(name, "fmi2ExitInitializationMode") == 0) {
        I->running = I->step && st <= 1 && I->worst <= 1;
        if (I->running) compiled_on(I);
    } else if (strcmp(name, "fmi2Terminate") == 0) I->running = 0;
    else if (strcmp(name, "fmi2Reset") == 0) { I->stepped = 0; fast_attach(I); } /* a new adapter */
}

FMI_FUNCTIONS(FORWARD)
FMI_FUNCTIONS0(FORWARD0)

/* All of vr[0..n) in the compiled step's array (and inputs, if asked). */
static int in_array(const Instance *I, const fmi2ValueReference vr[], size_t n, int inputs)
{
    for (size_t k = 0; k < n; ++k)
        if (vr[k] >= I->n_kslot || I->kslot[vr[k]] < 0 || (inputs && !I->kinput[vr[k]])) return 0;
    return 1;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    Instance *I = c;
    if (!I || !enter()) return fmi2Error;
    if (I->kfn && I->running && !I->n_held && in_array(I, vr, n, 1)) {
        for (size_t k = 0; k < n; ++k) I->kio[I->kslot[vr[k]]] = v[k];
        I->kdirty = 1;
        return fmi2OK;
    }
    int hold = I->running;
    for (size_t k = 0; hold && k < n; ++k) hold = vr[k] < I->n_is_input && I->is_input[vr[k]];
    if (hold && I->n_held + n > I->cap_held) {
        size_t cap = 2 * (I->n_held + n) + 16;
        fmi2ValueReference *a = realloc(I->held_vr, cap * sizeof *a);
        if (a) I->held_vr = a;
        fmi2Real *b = a ? realloc(I->held_v, cap * sizeof *b) : NULL;
        if (b) { I->held_v = b; I->cap_held = cap; } else hold = 0;
    }
    I->worst = fmi2OK;
    if (!hold) {
        fmi2Status st = settle(I);
        st = WORSE(st, p_fmi2SetReal(I->inner, vr, n, v));
        return WORSE(st, I->worst);
    }
    memcpy(I->held_vr + I->n_held, vr, n * sizeof *vr);
    memcpy(I->held_v + I->n_held, v, n * sizeof *v);
    I->n_held += n;
    I->copy_ok = I->learn = 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Instance *I = c;
    if (!I || !enter()) return fmi2Error;
    if (I->kfn && I->running && !I->n_held && in_array(I, vr, n, 0)) {
        if (I->kdirty && I->kout) I->kout(0.0, 0.0, I->kio, I->kn);
        I->kdirty = 0;
        for (size_t k = 0; k < n; ++k) v[k] = I->kio[I->kslot[vr[k]]];
        return fmi2OK;
    }
    if (I->copy_ok && n == I->n_plan && memcmp(vr, I->plan_vr, n * sizeof *vr) == 0) {
        memcpy(v, I->copy, n * sizeof *v);
        return fmi2OK;
    }
    if (I->learn && n) { /* the first read after a step: read these after the next one */
        I->copy_ok = 0;  /* the copy is of the old plan's variables */
        fmi2ValueReference *a = realloc(I->plan_vr, n * sizeof *a);
        fmi2Real *b = a ? realloc(I->copy, n * sizeof *b) : NULL;
        if (a) I->plan_vr = a;
        if (b) I->copy = b;
        PyGILState_STATE g = p_PyGILState_Ensure();
        release(I->plan_list);
        I->plan_list = b ? vr_list(vr, n) : NULL;
        p_PyErr_Clear();
        p_PyGILState_Release(g);
        if (I->plan_list) memcpy(I->plan_vr, vr, n * sizeof *vr);
        I->n_plan = I->plan_list ? n : 0;
    }
    I->learn = 0;
    I->worst = fmi2OK;
    fmi2Status st = flush(I); /* a read changes nothing: the copy stays valid */
    st = WORSE(st, p_fmi2GetReal(I->inner, vr, n, v));
    return WORSE(st, I->worst);
}

/* A step by the compiled kernel: time and step to the nanosecond as ShakeSlave.do_step rounds them
 * (nearbyint rounds half to even, as Python's round), then the adapter told of any flags. */
static fmi2Status compiled_step(Instance *I, fmi2Real t, fmi2Real h)
{
    double tr = nearbyint(t * 1e9) / 1e9, hr = nearbyint(h * 1e9) / 1e9;
    int32_t flags = I->kfn(tr, hr ? hr : h, I->kio, I->kn);
    I->kdirty = 0; /* the step's outputs are of the inputs it held */
    I->stepped = 1;
    I->learn = I->copy_ok = 0;
    if (!flags) {
        I->last_time = t + h;
        return fmi2OK;
    }
    fmi2Status st = fmi2Error;
    char why[512] = "";
    PyGILState_STATE g = p_PyGILState_Ensure();
    PyObject *args = p_PyTuple_New(3), *r = NULL;
    if (args) {
        p_PyTuple_SetItem(args, 0, p_PyLong_FromUnsignedLong((unsigned long)flags));
        p_PyTuple_SetItem(args, 1, p_PyFloat_FromDouble(t));
        p_PyTuple_SetItem(args, 2, p_PyFloat_FromDouble(h));
        if (!p_PyErr_Occurred()) r = p_PyObject_CallObject(I->kevent, args);
    }
    if (r) {
        st = r == p_None ? fmi2Discard : fmi2OK;
        I->last_time = r == p_None ? t : t + h;
    } else {
        snprintf(why, sizeof why, "fmi2DoStep at t=%g s failed in reporting the compiled step's flags %d", t, (int)flags);
    }
    p_PyErr_Clear();
    release(r);
    release(args);
    ptrdiff_t queued = p_PyList_Size(I->queue);
    p_PyErr_Clear();
    p_PyGILState_Release(g);
    if (queued > 0) p_fmi2GetInteger(I->inner, NULL, 0, NULL);
    if (why[0]) log_to(&I->mine, "", fmi2Error, "logStatusError", why);
    return WORSE(st, I->worst);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noprior)
{
    Instance *I = c;
    if (!I || !enter()) return fmi2Error;
    I->worst = fmi2OK;
    if (!I->running) {
        fmi2Status st = settle(I);
        st = WORSE(st, p_fmi2DoStep(I->inner, t, h, noprior));
        return WORSE(st, I->worst);
    }
    if (I->kfn && !I->n_held && h > 0.0 && h < INFINITY) return compiled_step(I, t, h);
    fmi2Status st = fmi2OK;
    char why[512] = "";
    PyGILState_STATE g = p_PyGILState_Ensure();
    PyObject *args = p_PyTuple_New(5), *vals = NULL, *r = NULL;
    if (args) {
        p_PyTuple_SetItem(args, 0, p_PyFloat_FromDouble(t));
        p_PyTuple_SetItem(args, 1, p_PyFloat_FromDouble(h));
        PyObject *vrs = p_None;
        if (I->n_held) {
            /* the same list object while the same inputs are set (fast_step keeps its setter for it) */
            size_t n = I->n_held;
            if (!(I->held_list && n == I->n_last && memcmp(I->held_vr, I->last_vr, n * sizeof *I->last_vr) == 0)) {
                release(I->held_list);
                I->held_list = NULL;
                I->n_last = 0;
                if (n > I->cap_last) {
                    fmi2ValueReference *a = realloc(I->last_vr, n * sizeof *a);
                    if (a) { I->last_vr = a; I->cap_last = n; }
                }
                if (n <= I->cap_last && (I->held_list = vr_list(I->held_vr, n))) {
                    memcpy(I->last_vr, I->held_vr, n * sizeof *I->last_vr);
                    I->n_last = n;
                }
            }
            vrs = I->held_list;
            if (vrs) p_Py_IncRef(vrs);
            vals = p_PyList_New((ptrdiff_t)I->n_held);
            for (size_t k = 0; vals && k < I->n_held; ++k)
                p_PyList_SetItem(vals, (ptrdiff_t)k, p_PyFloat_FromDouble(I->held_v[k]));
        } else {
            p_Py_IncRef(p_None);
        }
        p_PyTuple_SetItem(args, 2, vrs);
        if (!vals) { vals = p_None; p_Py_IncRef(p_None); }
        p_PyTuple_SetItem(args, 3, vals);
        PyObject *out = I->n_plan ? I->plan_list : p_None;
        p_Py_IncRef(out);
        p_PyTuple_SetItem(args, 4, out);
        if (!p_PyErr_Occurred()) r = p_PyObject_CallObject(I->step, args);
    }
    I->n_held = 0;
    I->copy_ok = 0;
    if (!r) { /* not expected (fast_step catches what a step raises): say what it was */
        PyObject *type, *value, *tb, *text = NULL;
        p_PyErr_Fetch(&type, &value, &tb);
        if (value) text = p_PyObject_Str(value);
        snprintf(why, sizeof why, "fmi2DoStep at t=%g s failed: %s", t,
                 text && p_PyUnicode_AsUTF8(text) ? p_PyUnicode_AsUTF8(text) : "a Python error");
        p_PyErr_Clear();
        release(text);
        release(type);
        release(value);
        release(tb);
        st = fmi2Error;
    } else if (r == p_None) {
        st = fmi2Discard;
        I->last_time = t;
    } else {
        ptrdiff_t n = p_PyList_Size(r);
        if (n == (ptrdiff_t)I->n_plan) {
            for (ptrdiff_t k = 0; k < n; ++k) I->copy[k] = p_PyFloat_AsDouble(p_PyList_GetItem(r, k));
            I->copy_ok = n > 0 && !p_PyErr_Occurred();
        }
        p_PyErr_Clear();
        I->last_time = t + h;
    }
    release(r);
    release(args);
    ptrdiff_t queued = p_PyList_Size(I->queue); /* what the adapter logged during the step */
    p_PyErr_Clear();
    p_PyGILState_Release(g);
    I->stepped = 1;
    I->learn = 1;
    /* pythonfmu's wrapper passes the log queue to the importer (and clears it) after any call: an
     * fmi2GetInteger of nothing reads no variable and does just that */
    if (queued > 0) p_fmi2GetInteger(I->inner, NULL, 0, NULL);
    if (why[0]) log_to(&I->mine, "", fmi2Error, "logStatusError", why);
    return WORSE(st, I->worst);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    Instance *I = c;
    if (!I || !enter()) return fmi2Error;
    if (I->stepped && k == fmi2LastSuccessfulTime && v) { /* the wrapper saw no step of fast_step's */
        *v = I->last_time;
        return fmi2OK;
    }
    I->worst = fmi2OK;
    fmi2Status st = settle(I);
    st = WORSE(st, p_fmi2GetRealStatus(I->inner, k, v));
    return WORSE(st, I->worst);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return enter() ? p_fmi2GetTypesPlatform() : "default"; }
EXPORT const char *fmi2GetVersion(void) { return enter() ? p_fmi2GetVersion() : "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging)
{
    if (!enter()) {
        log_to(callbacks, name, fmi2Error, "logStatusError", report);
        return NULL;
    }
    if (logging) log_to(callbacks, name, fmi2OK, "logAll", report);
    Instance *I = calloc(1, sizeof *I);
    if (!I) return NULL;
    if (callbacks) I->host = *callbacks;
    I->mine = I->host;
    I->mine.logger = note;
    I->mine.componentEnvironment = I;
    I->inner = p_fmi2Instantiate(name, type, guid, resources, &I->mine, visible, logging);
    if (!I->inner) { free(I); return NULL; }
    fast_attach(I);
    return I;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *I = c;
    if (!I || !enter()) return;
    fast_detach(I);
    p_fmi2FreeInstance(I->inner);
    free(I->held_vr);
    free(I->held_v);
    free(I->plan_vr);
    free(I->copy);
    free(I->last_vr);
    free(I);
}
