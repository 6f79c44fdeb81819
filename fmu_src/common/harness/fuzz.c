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

static void fuzz_instance(int version, int ops) {
    fmi2CallbackFunctions cb = {log2cb, calloc, free, NULL, NULL};
    void *c;
    const char *token = pick(10) == 0 ? "{bad-token}" : INSTANTIATION_TOKEN;
    void *states[3] = {NULL, NULL, NULL};
    double t = 0.0;
    int k;
    if (version == 2)
        c = fmi2Instantiate(pick(15) ? "fuzz" : "", pick(15) ? fmi2CoSimulation : fmi2ModelExchange, token, "", &cb,
                            fmi2False, (fmi2Boolean)pick(2));
    else
        c = fmi3InstantiateCoSimulation(pick(15) ? "fuzz" : NULL, token, "", fmi3False, (fmi3Boolean)pick(2),
                                        fmi3False, fmi3False, NULL, 0, NULL, log3cb, NULL);
    if (c == NULL) return;
    if (pick(2)) { /* a legal start half of the time, so that stepping is reached */
        if (version == 2) {
            fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
            fmi2EnterInitializationMode(c);
            fmi2ExitInitializationMode(c);
        } else {
            fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
            fmi3ExitInitializationMode(c);
        }
    }
    for (k = 0; k < ops; k++) {
        int op = pick(16);
        if (((ModelInstance *)c)->state == ST_ERROR && pick(2)) { /* recover half of the time */
            if (version == 2) {
                fmi2Reset(c);
                fmi2EnterInitializationMode(c);
                fmi2ExitInitializationMode(c);
            } else {
                fmi3Reset(c);
                fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
                fmi3ExitInitializationMode(c);
            }
            t = 0.0;
        }
        double dt = 0.1;
        switch (op) {
        case 0:
            if (version == 2) fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
            break;
        case 1:
            if (version == 2) fmi2EnterInitializationMode(c);
            else fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
            t = 0.0;
            break;
        case 2:
            if (version == 2) fmi2ExitInitializationMode(c);
            else fmi3ExitInitializationMode(c);
            break;
        case 3:
        case 4:
        case 5: { /* steps: mostly right, sometimes wrong time or size */
            double h = dt * (1 + pick(3));
            double tt = pick(8) ? t : t + (unif() - 0.5);
            if (pick(10) == 0) h = pick(2) ? NAN : -h;
            int st = version == 2 ? (int)fmi2DoStep(c, tt, h, fmi2True)
                                  : (int)fmi3DoStep(c, tt, h, fmi3True, NULL, NULL, NULL, NULL);
            if (st == 0) {
                t = tt + h;
                n_steps_ok++;
            }
            break;
        }
        case 6:
        case 7:
        case 8: { /* set */
            unsigned vrs[4];
            double dv[MAXV];
            int32_t iv[MAXV];
            int64_t lv[MAXV];
            int bv2[MAXV];
            bool bv3[MAXV];
            size_t nvr = 1 + (size_t)pick(3), total = 0, i, j, bad_at = (size_t)-1;
            HmVarType type = VT_FLOAT64;
            if (pick(4) == 0) bad_at = (size_t)pick(8);
            for (i = 0; i < nvr; i++) {
                const HmVar *v;
                size_t cnt;
                vrs[i] = random_vr(version, &v, &cnt);
                if (i == 0 && v) type = v->type;
                for (j = 0; j < cnt && total < MAXV; j++, total++) {
                    double x = v ? value_for(v, total == bad_at) : unif();
                    dv[total] = x;
                    iv[total] = (int32_t)(isfinite(x) && fabs(x) < 2e9 ? x : (double)pick(100) - 50);
                    lv[total] = pick(8) == 0 ? (int64_t)1 << 40 : (int64_t)iv[total];
                    bv2[total] = pick(2);
                    bv3[total] = pick(2) != 0;
                }
            }
            if (pick(10) == 0 && total > 0) total--; /* wrong nValues */
            if (version == 2) {
                if (type == VT_FLOAT64) fmi2SetReal(c, vrs, nvr, dv);
                else if (type == VT_INT32 || type == VT_ENUM) fmi2SetInteger(c, vrs, nvr, iv);
                else fmi2SetBoolean(c, vrs, nvr, bv2);
            } else {
                if (type == VT_FLOAT64) fmi3SetFloat64(c, vrs, nvr, dv, total);
                else if (type == VT_INT32) fmi3SetInt32(c, vrs, nvr, iv, total);
                else if (type == VT_ENUM) fmi3SetInt64(c, vrs, nvr, lv, total);
                else fmi3SetBoolean(c, vrs, nvr, bv3, total);
            }
            break;
        }
        case 9:
        case 10: { /* get */
            const HmVar *v;
            size_t cnt;
            unsigned vr = random_vr(version, &v, &cnt);
            double dv[MAXV];
            int32_t iv[MAXV];
            int64_t lv[MAXV];
            int bv2[MAXV];
            bool bv3[MAXV];
            HmVarType type = v ? v->type : (HmVarType)pick(4);
            if (version == 2) {
                if (type == VT_FLOAT64) fmi2GetReal(c, &vr, 1, dv);
                else if (type == VT_INT32 || type == VT_ENUM) fmi2GetInteger(c, &vr, 1, iv);
                else fmi2GetBoolean(c, &vr, 1, bv2);
            } else {
                size_t n = cnt < MAXV ? cnt : MAXV;
                if (type == VT_FLOAT64) fmi3GetFloat64(c, &vr, 1, dv, n);
                else if (type == VT_INT32) fmi3GetInt32(c, &vr, 1, iv, n);
                else if (type == VT_ENUM) fmi3GetInt64(c, &vr, 1, lv, n);
                else fmi3GetBoolean(c, &vr, 1, bv3, n);
            }
            break;
        }
        case 11: { /* FMU states */
            int s = pick(3);
            if (version == 2) {
                if (pick(2)) fmi2GetFMUstate(c, &states[s]);
                else if (states[s]) fmi2SetFMUstate(c, states[s]);
            } else {
                if (pick(2)) fmi3GetFMUState(c, &states[s]);
                else if (states[s]) fmi3SetFMUState(c, states[s]);
            }
            break;
        }
        case 12: { /* serialise, corrupt sometimes, deserialise */
            int s = pick(3);
            size_t size = 0;
            unsigned char *buf;
            if (!states[s]) break;
            if (version == 2) fmi2SerializedFMUstateSize(c, states[s], &size);
            else fmi3SerializedFMUStateSize(c, states[s], &size);
            if (size == 0 || size > (64u << 20)) break;
            buf = (unsigned char *)malloc(size);
            if (!buf) break;
            if ((version == 2 ? (int)fmi2SerializeFMUstate(c, states[s], (fmi2Byte *)buf, size)
                              : (int)fmi3SerializeFMUState(c, states[s], buf, size)) == 0) {
                size_t used = size;
                if (pick(3) == 0) buf[(size_t)pick((int)(size < 100000 ? size : 100000))] ^= (unsigned char)(1 + pick(255));
                if (pick(8) == 0) used = size - 1;
                if ((version == 2 ? (int)fmi2DeSerializeFMUstate(c, (fmi2Byte *)buf, used, &states[s])
                                  : (int)fmi3DeserializeFMUState(c, buf, used, &states[s])) == 0)
                    n_states_ok++;
            }
            free(buf);
            break;
        }
        case 13:
            if (version == 2) fmi2Reset(c);
            else fmi3Reset(c);
            t = 0.0;
            break;
        case 14:
            if (version == 2) fmi2Terminate(c);
            else fmi3Terminate(c);
            break;
        default: { /* unsupported functions, NULL arguments */
            if (version == 2) {
                fmi2Real r;
                fmi2GetRealStatus(c, fmi2LastSuccessfulTime, pick(2) ? &r : NULL);
                fmi2GetReal(c, NULL, 1, NULL);
                fmi2SetDebugLogging(c, (fmi2Boolean)pick(2), 0, NULL);
            } else {
                fmi3GetFloat64(c, NULL, 1, NULL, 1);
                fmi3EnterEventMode(c);
                fmi3SetDebugLogging(c, (fmi3Boolean)pick(2), 0, NULL);
            }
            break;
        }
        }
    }
    for (k = 0; k < 3; k++) {
        if (!states[k]) continue;
        if (version == 2) fmi2FreeFMUstate(c, &states[k]);
        else fmi3FreeFMUState(c, &states[k]);
    }
    if (version == 2) fmi2FreeInstance(c);
    else fmi3FreeInstance(c);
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
