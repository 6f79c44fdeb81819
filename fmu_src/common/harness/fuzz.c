/* fuzz.c -- random FMI 2 / FMI 3 call sequences and values against one model, for a build with
 * -fsanitize=address,undefined (hm_controller.fmu.checks.run_fuzz). Compiled together with the
 * model's sources, hm_fmu.c and both API files. Any sanitizer report aborts the process; a normal
 * exit (code 0) after the requested number of operations means nothing was found.
 *
 * Usage: fuzz SEED OPERATIONS
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "hm_fmu.h"

#define STR2(x) #x
#define STR(x) STR2(x)
#define MODEL_NAME_STR STR(MODEL_IDENTIFIER)

static uint64_t rng_state;
static uint64_t next_u64(void) { /* splitmix64 */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}
static int pick(int n) { return (int)(next_u64() % (uint64_t)n); }
static double unif(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }

static long n_messages, n_steps_ok, n_states_ok;
static void log2cb(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    char buf[2048];
    va_list ap;
    (void)env; (void)name; (void)st; (void)cat;
    va_start(ap, msg);
    vsnprintf(buf, sizeof buf, msg, ap);
    va_end(ap);
    n_messages++;
}
static void log3cb(fmi3InstanceEnvironment env, fmi3Status st, fmi3String cat, fmi3String msg) {
    (void)env; (void)st; (void)cat;
    if (msg && strlen(msg) < 4096) n_messages++;
}

/* A value for variable v: in range, or (bad) at or beyond the edges, NaN or inf. */
static double value_for(const HmVar *v, int bad) {
    double lo = isfinite(v->min) ? v->min : -1e3, hi = isfinite(v->max) ? v->max : 1e3;
    if (!bad) return lo + (hi - lo) * unif();
    switch (pick(8)) {
    case 0: return NAN;
    case 1: return pick(2) ? INFINITY : -INFINITY;
    case 2: return lo;
    case 3: return hi;
    case 4: return lo - 1.0;
    case 5: return hi + 1.0;
    case 6: return (unif() - 0.5) * 1e12;
    default: return lo + (hi - lo) * unif();
    }
}

static unsigned random_vr(int version, const HmVar **var, size_t *count) {
    const HmVar *v = &MODEL_VARS[pick((int)MODEL_NVARS)];
    *var = v;
    if (pick(20) == 0) { /* an unknown reference */
        *var = NULL;
        *count = 1;
        return 5000u + (unsigned)pick(1000);
    }
    if (version == 3) {
        *count = v->count;
        return v->vr;
    }
    *count = 1;
    return v->vr + (unsigned)pick((int)v->count);
}

#define MAXV 256

/* One instance under fuzzing: its FMI version, handle, saved FMU states and the time reached. */
typedef struct {
    int version;
    void *c;
    void *states[3];
    double t;
} FuzzInstance;

/* Instantiate (sometimes with a bad token, an empty name or Model Exchange): NULL if refused. */
static void *fuzz_instantiate(int version, fmi2CallbackFunctions *cb) {
    const char *token = pick(10) == 0 ? "{bad-token}" : INSTANTIATION_TOKEN;
    if (version == 2)
        return fmi2Instantiate(pick(15) ? "fuzz" : "", pick(15) ? fmi2CoSimulation : fmi2ModelExchange, token, "", cb,
                               fmi2False, (fmi2Boolean)pick(2));
    return fmi3InstantiateCoSimulation(pick(15) ? "fuzz" : NULL, token, "", fmi3False, (fmi3Boolean)pick(2),
                                       fmi3False, fmi3False, NULL, 0, NULL, log3cb, NULL);
}

/* The legal start: (FMI 2 setupExperiment,) enter and exit initialisation mode. */
static void fuzz_legal_start(const FuzzInstance *f) {
    if (f->version == 2) {
        fmi2SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(f->c);
        fmi2ExitInitializationMode(f->c);
    } else {
        fmi3EnterInitializationMode(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        fmi3ExitInitializationMode(f->c);
    }
}

/* Out of the error state half of the time: reset and initialise again. */
static void fuzz_recover(FuzzInstance *f) {
    if (((ModelInstance *)f->c)->state != ST_ERROR || !pick(2)) return;
    if (f->version == 2) {
        fmi2Reset(f->c);
        fmi2EnterInitializationMode(f->c);
        fmi2ExitInitializationMode(f->c);
    } else {
        fmi3Reset(f->c);
        fmi3EnterInitializationMode(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        fmi3ExitInitializationMode(f->c);
    }
    f->t = 0.0;
}

/* A step: mostly right, sometimes at a wrong time, of a wrong size, NaN or negative. */
static void op_step(FuzzInstance *f) {
    const double dt = 0.1;
    double h = dt * (1 + pick(3));
    double tt = pick(8) ? f->t : f->t + (unif() - 0.5);
    if (pick(10) == 0) h = pick(2) ? NAN : -h;
    int st = f->version == 2 ? (int)fmi2DoStep(f->c, tt, h, fmi2True)
                             : (int)fmi3DoStep(f->c, tt, h, fmi3True, NULL, NULL, NULL, NULL);
    if (st == 0) {
        f->t = tt + h;
        n_steps_ok++;
    }
}

/* The values of one set call in every type, drawn for the variables picked. */
typedef struct {
    unsigned vrs[4];
    double dv[MAXV];
    int32_t iv[MAXV];
    int64_t lv[MAXV];
    int bv2[MAXV];
    bool bv3[MAXV];
    size_t nvr, total;
    HmVarType type;
} SetValues;

/* 1..3 random references (the type of the first one decides the call) and their values, one of
 * them bad a quarter of the time (value_for); sometimes one value too few. */
static void draw_set_values(int version, SetValues *sv) {
    size_t i, j, bad_at = (size_t)-1;
    sv->nvr = 1 + (size_t)pick(3);
    sv->total = 0;
    sv->type = VT_FLOAT64;
    if (pick(4) == 0) bad_at = (size_t)pick(8);
    for (i = 0; i < sv->nvr; i++) {
        const HmVar *v;
        size_t cnt;
        sv->vrs[i] = random_vr(version, &v, &cnt);
        if (i == 0 && v) sv->type = v->type;
        for (j = 0; j < cnt && sv->total < MAXV; j++, sv->total++) {
            const size_t at = sv->total;
            double x = v ? value_for(v, at == bad_at) : unif();
            sv->dv[at] = x;
            sv->iv[at] = (int32_t)(isfinite(x) && fabs(x) < 2e9 ? x : (double)pick(100) - 50);
            sv->lv[at] = pick(8) == 0 ? (int64_t)1 << 40 : (int64_t)sv->iv[at];
            sv->bv2[at] = pick(2);
            sv->bv3[at] = pick(2) != 0;
        }
    }
    if (pick(10) == 0 && sv->total > 0) sv->total--; /* wrong nValues */
}

static void op_set(const FuzzInstance *f) {
    SetValues sv;
    draw_set_values(f->version, &sv);
    if (f->version == 2) {
        if (sv.type == VT_FLOAT64) fmi2SetReal(f->c, sv.vrs, sv.nvr, sv.dv);
        else if (sv.type == VT_INT32 || sv.type == VT_ENUM) fmi2SetInteger(f->c, sv.vrs, sv.nvr, sv.iv);
        else fmi2SetBoolean(f->c, sv.vrs, sv.nvr, sv.bv2);
    } else {
        if (sv.type == VT_FLOAT64) fmi3SetFloat64(f->c, sv.vrs, sv.nvr, sv.dv, sv.total);
        else if (sv.type == VT_INT32) fmi3SetInt32(f->c, sv.vrs, sv.nvr, sv.iv, sv.total);
        else if (sv.type == VT_ENUM) fmi3SetInt64(f->c, sv.vrs, sv.nvr, sv.lv, sv.total);
        else fmi3SetBoolean(f->c, sv.vrs, sv.nvr, sv.bv3, sv.total);
    }
}

/* A get of one random reference (an unknown one with a random type). */
static void op_get(const FuzzInstance *f) {
    const HmVar *v;
    size_t cnt;
    unsigned vr = random_vr(f->version, &v, &cnt);
    double dv[MAXV];
    int32_t iv[MAXV];
    int64_t lv[MAXV];
    int bv2[MAXV];
    bool bv3[MAXV];
    HmVarType type = v ? v->type : (HmVarType)pick(4);
    if (f->version == 2) {
        if (type == VT_FLOAT64) fmi2GetReal(f->c, &vr, 1, dv);
        else if (type == VT_INT32 || type == VT_ENUM) fmi2GetInteger(f->c, &vr, 1, iv);
        else fmi2GetBoolean(f->c, &vr, 1, bv2);
    } else {
        size_t n = cnt < MAXV ? cnt : MAXV;
        if (type == VT_FLOAT64) fmi3GetFloat64(f->c, &vr, 1, dv, n);
        else if (type == VT_INT32) fmi3GetInt32(f->c, &vr, 1, iv, n);
        else if (type == VT_ENUM) fmi3GetInt64(f->c, &vr, 1, lv, n);
        else fmi3GetBoolean(f->c, &vr, 1, bv3, n);
    }
}

/* Get an FMU state into one of three slots, or set a saved one. */
static void op_state(FuzzInstance *f) {
    int s = pick(3);
    if (f->version == 2) {
        if (pick(2)) fmi2GetFMUstate(f->c, &f->states[s]);
        else if (f->states[s]) fmi2SetFMUstate(f->c, f->states[s]);
    } else {
        if (pick(2)) fmi3GetFMUState(f->c, &f->states[s]);
        else if (f->states[s]) fmi3SetFMUState(f->c, f->states[s]);
    }
}

/* Serialise a saved state, corrupt a byte or drop the last one sometimes, deserialise it. */
static void op_serialize(FuzzInstance *f) {
    int s = pick(3);
    size_t size = 0;
    unsigned char *buf;
    if (!f->states[s]) return;
    if (f->version == 2) fmi2SerializedFMUstateSize(f->c, f->states[s], &size);
    else fmi3SerializedFMUStateSize(f->c, f->states[s], &size);
    if (size == 0 || size > (64u << 20)) return;
    buf = (unsigned char *)malloc(size);
    if (!buf) return;
    if ((f->version == 2 ? (int)fmi2SerializeFMUstate(f->c, f->states[s], (fmi2Byte *)buf, size)
                         : (int)fmi3SerializeFMUState(f->c, f->states[s], buf, size)) == 0) {
        size_t used = size;
        if (pick(3) == 0) buf[(size_t)pick((int)(size < 100000 ? size : 100000))] ^= (unsigned char)(1 + pick(255));
        if (pick(8) == 0) used = size - 1;
        if ((f->version == 2 ? (int)fmi2DeSerializeFMUstate(f->c, (fmi2Byte *)buf, used, &f->states[s])
                             : (int)fmi3DeserializeFMUState(f->c, buf, used, &f->states[s])) == 0)
            n_states_ok++;
    }
    free(buf);
}

/* Unsupported functions and NULL arguments. */
static void op_unsupported(const FuzzInstance *f) {
    if (f->version == 2) {
        fmi2Real r;
        fmi2GetRealStatus(f->c, fmi2LastSuccessfulTime, pick(2) ? &r : NULL);
        fmi2GetReal(f->c, NULL, 1, NULL);
        fmi2SetDebugLogging(f->c, (fmi2Boolean)pick(2), 0, NULL);
    } else {
        fmi3GetFloat64(f->c, NULL, 1, NULL, 1);
        fmi3EnterEventMode(f->c);
        fmi3SetDebugLogging(f->c, (fmi3Boolean)pick(2), 0, NULL);
    }
}

/* The mode changes: FMI 2 setupExperiment (op 0), enter (1) and exit (2) initialisation mode,
 * reset (13), terminate (14), in any state (illegal sequences must be refused). */
static void op_mode(FuzzInstance *f, int op) {
    const int v2 = f->version == 2;
    switch (op) {
    case 0:
        if (v2) fmi2SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        break;
    case 1:
        if (v2) fmi2EnterInitializationMode(f->c);
        else fmi3EnterInitializationMode(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        f->t = 0.0;
        break;
    case 2:
        if (v2) fmi2ExitInitializationMode(f->c);
        else fmi3ExitInitializationMode(f->c);
        break;
    case 13:
        if (v2) fmi2Reset(f->c);
        else fmi3Reset(f->c);
        f->t = 0.0;
        break;
    default:
        if (v2) fmi2Terminate(f->c);
        else fmi3Terminate(f->c);
        break;
    }
}

/* One random operation: op 0-2, 13, 14 mode changes, 3-5 steps, 6-8 set, 9-10 get, 11 FMU
 * states, 12 serialisation, 15 unsupported calls. */
static void fuzz_operation(FuzzInstance *f, int op) {
    if (op <= 2 || op == 13 || op == 14) op_mode(f, op);
    else if (op <= 5) op_step(f);
    else if (op <= 8) op_set(f);
    else if (op <= 10) op_get(f);
    else if (op == 11) op_state(f);
    else if (op == 12) op_serialize(f);
    else op_unsupported(f);
}

/* Free the saved states and the instance. */
static void fuzz_free(FuzzInstance *f) {
    int k;
    for (k = 0; k < 3; k++) {
        if (!f->states[k]) continue;
        if (f->version == 2) fmi2FreeFMUstate(f->c, &f->states[k]);
        else fmi3FreeFMUState(f->c, &f->states[k]);
    }
    if (f->version == 2) fmi2FreeInstance(f->c);
    else fmi3FreeInstance(f->c);
}

/* One instance of FMI `version` through `ops` random operations (a legal start half of the
 * time, so that stepping is reached). */
static void fuzz_instance(int version, int ops) {
    fmi2CallbackFunctions cb = {log2cb, calloc, free, NULL, NULL};
    FuzzInstance f = {version, NULL, {NULL, NULL, NULL}, 0.0};
    int k;
    f.c = fuzz_instantiate(version, &cb);
    if (f.c == NULL) return;
    if (pick(2)) fuzz_legal_start(&f);
    for (k = 0; k < ops; k++) {
        int op = pick(16);
        fuzz_recover(&f);
        fuzz_operation(&f, op);
    }
    fuzz_free(&f);
}

int main(int argc, char **argv) {
    long ops, done = 0;
    if (argc != 3) {
        fprintf(stderr, "usage: %s SEED OPERATIONS\n", argv[0]);
        return 2;
    }
    rng_state = strtoull(argv[1], NULL, 10);
    ops = strtol(argv[2], NULL, 10);
    while (done < ops) {
        int n = 20 + pick(200);
        fuzz_instance(pick(2) ? 2 : 3, n);
        done += n;
    }
    printf("fuzz %s: %ld operations (%ld successful steps, %ld states restored), %ld log messages, "
           "no sanitizer report\n", MODEL_NAME_STR, done, n_steps_ok, n_states_ok, n_messages);
    return 0;
}
