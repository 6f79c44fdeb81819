/* cosim_main.c -- a stand-alone C co-simulation of a small platoon through the FMI 2.0 binaries
 * (dlopen), for valgrind (hm_controller.fmu.checks.run_valgrind): a Leader (sinusoid), two CAVs
 * (HumanDriver MPC + HMController with constraints + Vehicle, Gauss-Seidel inside a CAV, plans
 * passed with age 1) and one upstream IDM vehicle; half-way an FMU state of every instance is
 * saved, serialised, deserialised, restored and re-run. Exit code 0 when every call succeeded and
 * the re-run was bit-identical.
 *
 * Usage: cosim_main STEPS LEADER.so GUID VEHICLE.so GUID DRIVER.so GUID CONTROLLER.so GUID
 * Value references are those of each model's config.h.
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define NPLAN 63 /* HMC_MAX_HORIZON - 1 of the FMU build */

typedef struct {
    void *lib;
    fmi2Component c;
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

static int failures;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    (void)env; (void)cat;
    if (st >= fmi2Error) fprintf(stderr, "%s: %s\n", name, msg);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

#define CHECK(call)                                                          \
    do {                                                                     \
        if ((call) > fmi2Warning) {                                          \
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

static void load(Fmu *f, const char *so, const char *guid, const char *name) {
    f->lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "dlopen %s: %s\n", so, dlerror());
        exit(3);
    }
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

static void set1(Fmu *f, fmi2ValueReference vr, double v) { CHECK(f->setReal(f->c, &vr, 1, &v)); }
static void seti(Fmu *f, fmi2ValueReference vr, int v) { CHECK(f->setInteger(f->c, &vr, 1, &v)); }
static void setb(Fmu *f, fmi2ValueReference vr, int v) { CHECK(f->setBoolean(f->c, &vr, 1, &v)); }
static double get1(Fmu *f, fmi2ValueReference vr) {
    double v = NAN;
    CHECK(f->getReal(f->c, &vr, 1, &v));
    return v;
}
static void setn(Fmu *f, fmi2ValueReference vr0, const double *v, int n) {
    fmi2ValueReference vr[NPLAN];
    int i;
    for (i = 0; i < n; i++) vr[i] = vr0 + (fmi2ValueReference)i;
    CHECK(f->setReal(f->c, vr, (size_t)n, v));
}
static void getn(Fmu *f, fmi2ValueReference vr0, double *v, int n) {
    fmi2ValueReference vr[NPLAN];
    int i;
    for (i = 0; i < n; i++) vr[i] = vr0 + (fmi2ValueReference)i;
    CHECK(f->getReal(f->c, vr, (size_t)n, v));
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
        fmi2ValueReference vr_valid = 21;
        set1(&p->drv[i], 1, vs[i]);
        set1(&p->drv[i], 2, vs[i - 1]);
        set1(&p->drv[i], 3, xs[i]);
        set1(&p->drv[i], 4, xs[i - 1]);
        if (i <= NCAV) {
            setn(&p->drv[i], 1000, p->mplan[i], NPLAN);
            setn(&p->drv[i], 1100, p->aplan[i], NPLAN);
        }
        CHECK(p->drv[i].doStep(p->drv[i].c, t, dt, fmi2True));
        u = get1(&p->drv[i], 20);
        CHECK(p->drv[i].getBoolean(p->drv[i].c, &vr_valid, 1, &valid));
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
            CHECK(c->doStep(c->c, t, dt, fmi2True));
            u = get1(c, 20);
            getn(c, 1100, p->plan[i], NPLAN);
            getn(c, 1200, p->mplan[i], NPLAN);
            getn(c, 1300, p->aplan[i], NPLAN);
        }
        set1(&p->veh[i], 1, u);
        CHECK(p->veh[i].doStep(p->veh[i].c, t, dt, fmi2True));
    }
    CHECK(p->leader.doStep(p->leader.c, t, dt, fmi2True));
    for (i = 1; i < NVEH; i++) {
        x[i] = get1(&p->veh[i], 2);
        v[i] = get1(&p->veh[i], 3);
    }
}

/* Save, serialise, deserialise (into a fresh state) and return the deserialised state. */
static fmi2FMUstate roundtrip(Fmu *f) {
    fmi2FMUstate s = NULL, s2 = NULL;
    size_t size = 0;
    fmi2Byte *buf;
    CHECK(f->getState(f->c, &s));
    CHECK(f->stateSize(f->c, s, &size));
    buf = (fmi2Byte *)malloc(size);
    if (!buf) exit(3);
    CHECK(f->serialize(f->c, s, buf, size));
    CHECK(f->deserialize(f->c, buf, size, &s2));
    free(buf);
    CHECK(f->freeState(f->c, &s));
    return s2;
}

int main(int argc, char **argv) {
    Platoon *p;
    int steps, k, i, half;
    double dt = 0.1, x[NVEH], v[NVEH], xa[NVEH], va[NVEH], gap0 = 12.0, L = 5.0;
    fmi2FMUstate saved[3 * NVEH + 1];
    double plan_h[NCAV + 1][NPLAN], mplan_h[NCAV + 1][NPLAN], aplan_h[NCAV + 1][NPLAN];
    int ns = 0;
    if (argc != 10) {
        fprintf(stderr, "usage: %s STEPS LEADER.so GUID VEHICLE.so GUID DRIVER.so GUID CONTROLLER.so GUID\n", argv[0]);
        return 2;
    }
    steps = atoi(argv[1]);
    half = steps / 2;
    p = (Platoon *)calloc(1, sizeof *p);
    if (!p) return 3;
    load(&p->leader, argv[2], argv[3], "leader");
    seti(&p->leader, 11, 1); /* sinusoid */
    set1(&p->leader, 16, 1.0);
    set1(&p->leader, 15, 6.0);
    CHECK(p->leader.exit_(p->leader.c));
    for (i = 1; i < NVEH; i++) {
        char name[32];
        double xi = -i * (gap0 + L);
        snprintf(name, sizeof name, "vehicle%d", i);
        load(&p->veh[i], argv[4], argv[5], name);
        set1(&p->veh[i], 11, xi);
        CHECK(p->veh[i].exit_(p->veh[i].c));
        snprintf(name, sizeof name, "driver%d", i);
        load(&p->drv[i], argv[6], argv[7], name);
        seti(&p->drv[i], 41, i <= NCAV ? 0 : 1);
        set1(&p->drv[i], 42, 0.5);
        set1(&p->drv[i], 48, 17.0);
        CHECK(p->drv[i].exit_(p->drv[i].c));
        if (i <= NCAV) {
            snprintf(name, sizeof name, "controller%d", i);
            load(&p->ctrl[i], argv[8], argv[9], name);
            set1(&p->ctrl[i], 46, 17.0);
            set1(&p->ctrl[i], 52, 7.0);
            set1(&p->ctrl[i], 55, -8.0);
            set1(&p->ctrl[i], 56, 4.0);
            set1(&p->ctrl[i], 59, 2.0);
            seti(&p->ctrl[i], 63, 2); /* linear gradient */
            set1(&p->ctrl[i], 66, 2.0);
            CHECK(p->ctrl[i].exit_(p->ctrl[i].c));
        }
    }
    for (k = 0; k < steps; k++) {
        if (k == half) { /* save every instance's state, and the master's plan buffers */
            memcpy(plan_h, p->plan, sizeof plan_h);
            memcpy(mplan_h, p->mplan, sizeof mplan_h);
            memcpy(aplan_h, p->aplan, sizeof aplan_h);
            saved[ns++] = roundtrip(&p->leader);
            for (i = 1; i < NVEH; i++) {
                saved[ns++] = roundtrip(&p->veh[i]);
                saved[ns++] = roundtrip(&p->drv[i]);
                if (i <= NCAV) saved[ns++] = roundtrip(&p->ctrl[i]);
            }
        }
        step(p, k, dt, x, v);
    }
    /* restore the half-way states and re-run: must be bit-identical */
    {
        int j = 0;
        Platoon *q = p;
        CHECK(q->leader.setState(q->leader.c, saved[j++]));
        for (i = 1; i < NVEH; i++) {
            CHECK(q->veh[i].setState(q->veh[i].c, saved[j++]));
            CHECK(q->drv[i].setState(q->drv[i].c, saved[j++]));
            if (i <= NCAV) CHECK(q->ctrl[i].setState(q->ctrl[i].c, saved[j++]));
        }
    }
    memcpy(p->plan, plan_h, sizeof plan_h);
    memcpy(p->mplan, mplan_h, sizeof mplan_h);
    memcpy(p->aplan, aplan_h, sizeof aplan_h);
    for (k = half; k < steps; k++) step(p, k, dt, xa, va);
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
    {
        int j = 0;
        CHECK(p->leader.freeState(p->leader.c, &saved[j++]));
        for (i = 1; i < NVEH; i++) {
            CHECK(p->veh[i].freeState(p->veh[i].c, &saved[j++]));
            CHECK(p->drv[i].freeState(p->drv[i].c, &saved[j++]));
            if (i <= NCAV) CHECK(p->ctrl[i].freeState(p->ctrl[i].c, &saved[j++]));
        }
    }
    CHECK(p->leader.terminate(p->leader.c));
    p->leader.freeInstance(p->leader.c);
    for (i = 1; i < NVEH; i++) {
        CHECK(p->veh[i].terminate(p->veh[i].c));
        p->veh[i].freeInstance(p->veh[i].c);
        CHECK(p->drv[i].terminate(p->drv[i].c));
        p->drv[i].freeInstance(p->drv[i].c);
        if (i <= NCAV) {
            CHECK(p->ctrl[i].terminate(p->ctrl[i].c));
            p->ctrl[i].freeInstance(p->ctrl[i].c);
        }
    }
    dlclose(p->leader.lib);
    for (i = 1; i < NVEH; i++) {
        dlclose(p->veh[i].lib);
        dlclose(p->drv[i].lib);
        if (i <= NCAV) dlclose(p->ctrl[i].lib);
    }
    printf("cosim: %d steps, %d vehicles, last speeds %.6f %.6f %.6f, failures %d\n", steps, NVEH - 1, v[1], v[2],
           v[3], failures);
    free(p);
    return failures == 0 ? 0 : 1;
}
