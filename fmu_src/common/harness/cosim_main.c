/* cosim_main.c -- a stand-alone C co-simulation of a small platoon through the FMI 2.0 binaries
 * (dlopen), for valgrind (hm_controller.fmu.checks.run_valgrind): a Leader (sinusoid), two CAVs
 * (HumanDriver MPC + HMController with constraints + Vehicle, Gauss-Seidel inside a CAV, plans
 * passed with age 1) and one upstream IDM vehicle; half-way an FMU state of every instance is
 * saved, serialised, deserialised, restored and re-run. Exit code 0 when every call succeeded and
 * the re-run was bit-identical. Compiled with -DCOSIM_FMI=3 it runs the FMI 3.0 binaries instead
 * (the same calls through the FMI 3 API; the mode codes are enumerations, set as Int64), e.g. the
 * aarch64-linux ones under qemu-user.
 *
 * Usage: cosim_main STEPS LEADER.so GUID VEHICLE.so GUID DRIVER.so GUID CONTROLLER.so GUID
 * (FMI 3: instantiation tokens instead of GUIDs). Value references are those of each model's
 * config.h. Prints the last speeds with 6 decimals and, on a second line, exactly (%.17g).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef COSIM_FMI
#define COSIM_FMI 2
#endif

#if COSIM_FMI == 3
#include "fmi3Functions.h"
typedef fmi3Instance Inst;
typedef fmi3FMUState State;
typedef fmi3ValueReference VRef;
typedef fmi3Byte Byte;
#else
#include "fmi2Functions.h"
typedef fmi2Component Inst;
typedef fmi2FMUstate State;
typedef fmi2ValueReference VRef;
typedef fmi2Byte Byte;
#endif

#define NPLAN 63 /* HMC_MAX_HORIZON - 1 of the FMU build */

#if COSIM_FMI == 3
typedef struct {
    void *lib;
    Inst c;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_;
    fmi3SetFloat64TYPE *setReal;
    fmi3SetInt32TYPE *setInt32;
    fmi3SetInt64TYPE *setInt64;
    fmi3SetBooleanTYPE *setBoolean;
    fmi3GetFloat64TYPE *getReal;
    fmi3GetBooleanTYPE *getBoolean;
    fmi3DoStepTYPE *doStep;
    fmi3GetFMUStateTYPE *getState;
    fmi3SetFMUStateTYPE *setState;
    fmi3FreeFMUStateTYPE *freeState;
    fmi3SerializedFMUStateSizeTYPE *stateSize;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3TerminateTYPE *terminate;
    fmi3FreeInstanceTYPE *freeInstance;
} Fmu;
#else
typedef struct {
    void *lib;
    Inst c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2GetRealTYPE *getReal;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2DoStepTYPE *doStep;
    fmi2GetFMUstateTYPE *getState;
    fmi2SetFMUstateTYPE *setState;
    fmi2FreeFMUstateTYPE *freeState;
    fmi2SerializedFMUstateSizeTYPE *stateSize;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *freeInstance;
} Fmu;
#endif

static int failures;

/* Status codes of both versions: OK 0, Warning 1, Discard 2, Error 3, Fatal 4. */
#define CHECK(call)                                                          \
    do {                                                                     \
        if ((int)(call) > 1) {                                               \
            fprintf(stderr, "%s:%d: %s failed\n", __FILE__, __LINE__, #call); \
            failures++;                                                      \
        }                                                                    \
    } while (0)

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return p;
}

static void *open_lib(const char *so) {
    void *lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s: %s\n", so, dlerror());
        exit(3);
    }
    return lib;
}

#if COSIM_FMI == 3
static void logger(fmi3InstanceEnvironment env, fmi3Status st, fmi3String cat, fmi3String msg) {
    (void)env; (void)cat;
    if (st >= fmi3Error) fprintf(stderr, "%s\n", msg);
}

static void load(Fmu *f, const char *so, const char *token, const char *name) {
    f->lib = open_lib(so);
    *(void **)&f->instantiate = sym(f->lib, "fmi3InstantiateCoSimulation");
    *(void **)&f->enter = sym(f->lib, "fmi3EnterInitializationMode");
    *(void **)&f->exit_ = sym(f->lib, "fmi3ExitInitializationMode");
    *(void **)&f->setReal = sym(f->lib, "fmi3SetFloat64");
    *(void **)&f->setInt32 = sym(f->lib, "fmi3SetInt32");
    *(void **)&f->setInt64 = sym(f->lib, "fmi3SetInt64");
    *(void **)&f->setBoolean = sym(f->lib, "fmi3SetBoolean");
    *(void **)&f->getReal = sym(f->lib, "fmi3GetFloat64");
    *(void **)&f->getBoolean = sym(f->lib, "fmi3GetBoolean");
    *(void **)&f->doStep = sym(f->lib, "fmi3DoStep");
    *(void **)&f->getState = sym(f->lib, "fmi3GetFMUState");
    *(void **)&f->setState = sym(f->lib, "fmi3SetFMUState");
    *(void **)&f->freeState = sym(f->lib, "fmi3FreeFMUState");
    *(void **)&f->stateSize = sym(f->lib, "fmi3SerializedFMUStateSize");
    *(void **)&f->serialize = sym(f->lib, "fmi3SerializeFMUState");
    *(void **)&f->deserialize = sym(f->lib, "fmi3DeserializeFMUState");
    *(void **)&f->terminate = sym(f->lib, "fmi3Terminate");
    *(void **)&f->freeInstance = sym(f->lib, "fmi3FreeInstance");
    f->c = f->instantiate(name, token, "", fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    if (!f->c) {
        fprintf(stderr, "instantiate %s failed\n", name);
        exit(3);
    }
    CHECK(f->enter(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
}

static void seti(Fmu *f, VRef vr, int v) {
    fmi3Int32 x = v;
    CHECK(f->setInt32(f->c, &vr, 1, &x, 1));
}
static void sete(Fmu *f, VRef vr, int v) { /* an enumeration */
    fmi3Int64 x = v;
    CHECK(f->setInt64(f->c, &vr, 1, &x, 1));
}
static void setb(Fmu *f, VRef vr, int v) {
    fmi3Boolean x = v ? fmi3True : fmi3False;
    CHECK(f->setBoolean(f->c, &vr, 1, &x, 1));
}
static int getb(Fmu *f, VRef vr) {
    fmi3Boolean x = fmi3False;
    CHECK(f->getBoolean(f->c, &vr, 1, &x, 1));
    return x ? 1 : 0;
}
static void setr(Fmu *f, const VRef *vr, size_t n, const double *v) { CHECK(f->setReal(f->c, vr, n, v, n)); }
static void getr(Fmu *f, const VRef *vr, size_t n, double *v) { CHECK(f->getReal(f->c, vr, n, v, n)); }
static void do_step(Fmu *f, double t, double dt) {
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = t;
    CHECK(f->doStep(f->c, t, dt, fmi3True, &event, &terminate, &early, &last));
}
#else
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    (void)env; (void)cat;
    if (st >= fmi2Error) fprintf(stderr, "%s: %s\n", name, msg);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static void load(Fmu *f, const char *so, const char *guid, const char *name) {
    f->lib = open_lib(so);
    *(void **)&f->instantiate = sym(f->lib, "fmi2Instantiate");
    *(void **)&f->setup = sym(f->lib, "fmi2SetupExperiment");
    *(void **)&f->enter = sym(f->lib, "fmi2EnterInitializationMode");
    *(void **)&f->exit_ = sym(f->lib, "fmi2ExitInitializationMode");
    *(void **)&f->setReal = sym(f->lib, "fmi2SetReal");
    *(void **)&f->setInteger = sym(f->lib, "fmi2SetInteger");
    *(void **)&f->setBoolean = sym(f->lib, "fmi2SetBoolean");
    *(void **)&f->getReal = sym(f->lib, "fmi2GetReal");
    *(void **)&f->getBoolean = sym(f->lib, "fmi2GetBoolean");
    *(void **)&f->doStep = sym(f->lib, "fmi2DoStep");
    *(void **)&f->getState = sym(f->lib, "fmi2GetFMUstate");
    *(void **)&f->setState = sym(f->lib, "fmi2SetFMUstate");
    *(void **)&f->freeState = sym(f->lib, "fmi2FreeFMUstate");
    *(void **)&f->stateSize = sym(f->lib, "fmi2SerializedFMUstateSize");
    *(void **)&f->serialize = sym(f->lib, "fmi2SerializeFMUstate");
    *(void **)&f->deserialize = sym(f->lib, "fmi2DeSerializeFMUstate");
    *(void **)&f->terminate = sym(f->lib, "fmi2Terminate");
    *(void **)&f->freeInstance = sym(f->lib, "fmi2FreeInstance");
    f->c = f->instantiate(name, fmi2CoSimulation, guid, "", &CALLBACKS, fmi2False, fmi2False);
    if (!f->c) {
        fprintf(stderr, "instantiate %s failed\n", name);
        exit(3);
    }
    CHECK(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(f->enter(f->c));
}

static void seti(Fmu *f, VRef vr, int v) { CHECK(f->setInteger(f->c, &vr, 1, &v)); }
static void sete(Fmu *f, VRef vr, int v) { seti(f, vr, v); } /* an enumeration: an Integer in FMI 2 */
static void setb(Fmu *f, VRef vr, int v) { CHECK(f->setBoolean(f->c, &vr, 1, &v)); }
static int getb(Fmu *f, VRef vr) {
    fmi2Boolean x = fmi2False;
    CHECK(f->getBoolean(f->c, &vr, 1, &x));
    return x ? 1 : 0;
}
static void setr(Fmu *f, const VRef *vr, size_t n, const double *v) { CHECK(f->setReal(f->c, vr, n, v)); }
static void getr(Fmu *f, const VRef *vr, size_t n, double *v) { CHECK(f->getReal(f->c, vr, n, v)); }
static void do_step(Fmu *f, double t, double dt) { CHECK(f->doStep(f->c, t, dt, fmi2True)); }
#endif

static void exit_init(Fmu *f) { CHECK(f->exit_(f->c)); }
static void set1(Fmu *f, VRef vr, double v) { setr(f, &vr, 1, &v); }
static double get1(Fmu *f, VRef vr) {
    double v = NAN;
    getr(f, &vr, 1, &v);
    return v;
}
/* A plan of n values from value reference vr0: n scalars vr0, vr0 + 1, ... in FMI 2, one array
 * variable in FMI 3. */
static void setn(Fmu *f, VRef vr0, const double *v, int n) {
#if COSIM_FMI == 3
    CHECK(f->setReal(f->c, &vr0, 1, v, (size_t)n));
#else
    VRef vr[NPLAN];
    int i;
    for (i = 0; i < n; i++) vr[i] = vr0 + (VRef)i;
    setr(f, vr, (size_t)n, v);
#endif
}
static void getn(Fmu *f, VRef vr0, double *v, int n) {
#if COSIM_FMI == 3
    CHECK(f->getReal(f->c, &vr0, 1, v, (size_t)n));
#else
    VRef vr[NPLAN];
    int i;
    for (i = 0; i < n; i++) vr[i] = vr0 + (VRef)i;
    getr(f, vr, (size_t)n, v);
#endif
}

/* Save, serialise, deserialise (into a fresh state) and return the deserialised state. */
static State roundtrip(Fmu *f) {
    State s = NULL, s2 = NULL;
    size_t size = 0;
    Byte *buf;
    CHECK(f->getState(f->c, &s));
    CHECK(f->stateSize(f->c, s, &size));
    buf = (Byte *)malloc(size);
    if (!buf) exit(3);
    CHECK(f->serialize(f->c, s, buf, size));
    CHECK(f->deserialize(f->c, buf, size, &s2));
    free(buf);
    CHECK(f->freeState(f->c, &s));
    return s2;
}
static void restore(Fmu *f, State s) { CHECK(f->setState(f->c, s)); }
static void release(Fmu *f, State *s) { CHECK(f->freeState(f->c, s)); }
static void finish(Fmu *f) {
    CHECK(f->terminate(f->c));
    f->freeInstance(f->c);
}

#define NCAV 2
#define NVEH 4 /* leader, 2 CAVs, 1 upstream */

typedef struct {
    Fmu leader, veh[NVEH], drv[NVEH], ctrl[NCAV + 1];
    double plan[NCAV + 1][NPLAN], mplan[NCAV + 1][NPLAN], aplan[NCAV + 1][NPLAN];
} Platoon;

static void step(Platoon *p, int k, double dt, double *x, double *v) {
    double t = k * dt;
    int i;
    double xs[NVEH], vs[NVEH], plans_prev[NCAV + 1][NPLAN];
    xs[0] = get1(&p->leader, 1);
    vs[0] = get1(&p->leader, 2);
    for (i = 1; i < NVEH; i++) {
        xs[i] = get1(&p->veh[i], 2);
        vs[i] = get1(&p->veh[i], 3);
    }
    memcpy(plans_prev, p->plan, sizeof plans_prev);
    for (i = 1; i < NVEH; i++) {
        double u;
        int valid = 0;
        set1(&p->drv[i], 1, vs[i]);
        set1(&p->drv[i], 2, vs[i - 1]);
        set1(&p->drv[i], 3, xs[i]);
        set1(&p->drv[i], 4, xs[i - 1]);
        if (i <= NCAV) {
            setn(&p->drv[i], 1000, p->mplan[i], NPLAN);
            setn(&p->drv[i], 1100, p->aplan[i], NPLAN);
        }
        do_step(&p->drv[i], t, dt);
        u = get1(&p->drv[i], 20);
        valid = getb(&p->drv[i], 21);
        if (i <= NCAV) {
            Fmu *c = &p->ctrl[i];
            set1(c, 1, vs[i]);
            set1(c, 2, vs[i - 1]);
            set1(c, 3, xs[i]);
            set1(c, 4, xs[i - 1]);
            set1(c, 5, u);
            setb(c, 6, valid);
            setb(c, 7, i >= 2);
            seti(c, 8, 1);
            if (i >= 2) setn(c, 1000, plans_prev[i - 1], NPLAN);
            do_step(c, t, dt);
            u = get1(c, 20);
            getn(c, 1100, p->plan[i], NPLAN);
            getn(c, 1200, p->mplan[i], NPLAN);
            getn(c, 1300, p->aplan[i], NPLAN);
        }
        set1(&p->veh[i], 1, u);
        do_step(&p->veh[i], t, dt);
    }
    do_step(&p->leader, t, dt);
    for (i = 1; i < NVEH; i++) {
        x[i] = get1(&p->veh[i], 2);
        v[i] = get1(&p->veh[i], 3);
    }
}

/* Initial gap between consecutive vehicles [m] and vehicle length [m] of the run. */
#define GAP0 12.0
#define LENGTH 5.0

/* Load every FMU of the platoon (argv as in the usage line) and set the parameters of this run
 * by the value references of each model's config.h; every other parameter keeps its start value. */
static void load_platoon(Platoon *p, char **argv) {
    int i;
    load(&p->leader, argv[2], argv[3], "leader");
    sete(&p->leader, 11, 1); /* sinusoid */
    set1(&p->leader, 16, 1.0);
    set1(&p->leader, 15, 6.0);
    exit_init(&p->leader);
    for (i = 1; i < NVEH; i++) {
        char name[32];
        double xi = -i * (GAP0 + LENGTH);
        snprintf(name, sizeof name, "vehicle%d", i);
        load(&p->veh[i], argv[4], argv[5], name);
        set1(&p->veh[i], 11, xi);
        exit_init(&p->veh[i]);
        snprintf(name, sizeof name, "driver%d", i);
        load(&p->drv[i], argv[6], argv[7], name);
        sete(&p->drv[i], 41, i <= NCAV ? 0 : 1);
        set1(&p->drv[i], 42, 0.5);
        set1(&p->drv[i], 48, 17.0);
        exit_init(&p->drv[i]);
        if (i <= NCAV) {
            snprintf(name, sizeof name, "controller%d", i);
            load(&p->ctrl[i], argv[8], argv[9], name);
            set1(&p->ctrl[i], 46, 17.0);
            set1(&p->ctrl[i], 52, 7.0);
            set1(&p->ctrl[i], 55, -8.0);
            set1(&p->ctrl[i], 56, 4.0);
            set1(&p->ctrl[i], 59, 2.0);
            sete(&p->ctrl[i], 63, 2); /* linear gradient */
            set1(&p->ctrl[i], 66, 2.0);
            exit_init(&p->ctrl[i]);
        }
    }
}

/* Largest number of FMU instances of the platoon. */
#define NINST (3 * NVEH + 1)

/* The instances in one fixed order (leader; per vehicle its Vehicle, HumanDriver and, for a
 * CAV, HMController), the order of every loop over them; returns their number. */
static int platoon_instances(Platoon *p, Fmu *out[NINST]) {
    int i, n = 0;
    out[n++] = &p->leader;
    for (i = 1; i < NVEH; i++) {
        out[n++] = &p->veh[i];
        out[n++] = &p->drv[i];
        if (i <= NCAV) out[n++] = &p->ctrl[i];
    }
    return n;
}

/* Every instance's FMU state (serialised and deserialised) and the master's plan buffers. */
typedef struct {
    State s[NINST];
    double plan[NCAV + 1][NPLAN], mplan[NCAV + 1][NPLAN], aplan[NCAV + 1][NPLAN];
} Checkpoint;

static void checkpoint_save(Platoon *p, Fmu *const *all, int n, Checkpoint *cp) {
    int j;
    memcpy(cp->plan, p->plan, sizeof cp->plan);
    memcpy(cp->mplan, p->mplan, sizeof cp->mplan);
    memcpy(cp->aplan, p->aplan, sizeof cp->aplan);
    for (j = 0; j < n; j++) cp->s[j] = roundtrip(all[j]);
}

static void checkpoint_restore(Platoon *p, Fmu *const *all, int n, const Checkpoint *cp) {
    int j;
    for (j = 0; j < n; j++) restore(all[j], cp->s[j]);
    memcpy(p->plan, cp->plan, sizeof cp->plan);
    memcpy(p->mplan, cp->mplan, sizeof cp->mplan);
    memcpy(p->aplan, cp->aplan, sizeof cp->aplan);
}

/* The re-run from the checkpoint must end bit-identical to the first run, and finite. */
static void compare_runs(const double *x, const double *v, const double *xa, const double *va) {
    int i;
    for (i = 1; i < NVEH; i++) {
        if (memcmp(&xa[i], &x[i], sizeof x[i]) != 0 || memcmp(&va[i], &v[i], sizeof v[i]) != 0) {
            fprintf(stderr, "vehicle %d: the re-run from the restored states differs\n", i);
            failures++;
        }
    }
    for (i = 1; i < NVEH; i++) {
        if (!(isfinite(x[i]) && isfinite(v[i]))) {
            fprintf(stderr, "vehicle %d not finite\n", i);
            failures++;
        }
    }
}

int main(int argc, char **argv) {
    Platoon *p;
    Fmu *all[NINST];
    Checkpoint cp;
    int steps, k, j, n, half;
    double dt = 0.1, x[NVEH], v[NVEH], xa[NVEH], va[NVEH];
    if (argc != 10 || (steps = atoi(argv[1])) < 1) {
        fprintf(stderr, "usage: %s STEPS LEADER.so GUID VEHICLE.so GUID DRIVER.so GUID CONTROLLER.so GUID "
                "(STEPS >= 1)\n", argv[0]);
        return 2;
    }
    half = steps / 2;
    p = (Platoon *)calloc(1, sizeof *p);
    if (!p) return 3;
    load_platoon(p, argv);
    n = platoon_instances(p, all);
    for (k = 0; k < steps; k++) {
        if (k == half) checkpoint_save(p, all, n, &cp); /* every instance's state, half-way */
        step(p, k, dt, x, v);
    }
    /* restore the half-way states and re-run: must be bit-identical */
    checkpoint_restore(p, all, n, &cp);
    for (k = half; k < steps; k++) step(p, k, dt, xa, va);
    compare_runs(x, v, xa, va);
    for (j = 0; j < n; j++) release(all[j], &cp.s[j]);
    for (j = 0; j < n; j++) finish(all[j]);
    for (j = 0; j < n; j++) dlclose(all[j]->lib);
    printf("cosim: %d steps, %d vehicles, last speeds %.6f %.6f %.6f, failures %d\n", steps, NVEH - 1, v[1], v[2],
           v[3], failures);
    printf("exact speeds %.17g %.17g %.17g\n", v[1], v[2], v[3]);
    free(p);
    return failures == 0 ? 0 : 1;
}
