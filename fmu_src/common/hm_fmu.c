/* hm_fmu.c -- version-independent part of the FMI glue: life cycle, state machine, logging,
 * generic get/set through the model's variable table, fixed-step time keeping and FMU states.
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include "hm_fmu.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define HM_SNAPSHOT_MAGIC 0x484d4346u /* "HMCF" */
/* Version of the snapshot layout: bump it when ModelData (config.h) or HmSnapshot changes in a
 * way its sizes do not show (a reordering); the layout id below also hashes the sizes, the model,
 * the pointer width and the byte order, so a state of another build or platform is refused. */
#define HM_SNAPSHOT_VERSION 2u
#define HM_STR2(x) #x
#define HM_STR(x) HM_STR2(x)

struct HmSnapshot {
    uint32_t magic;
    uint32_t size;
    uint64_t checksum; /* FNV-1a of the snapshot with this field zeroed */
    uint64_t layout;   /* layout_id() of the build that saved it */
    HmState state;
    int64_t nSteps;
    double t0;
    bool stopTimeDefined;
    double stopTime;
    bool dirty;
    ModelData d;
};

static const char *state_name(HmState s) {
    switch (s) {
    case ST_START_END: return "StartAndEnd";
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INIT_MODE: return "InitializationMode";
    case ST_STEP_MODE: return "StepMode";
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error";
    case ST_FATAL: return "Fatal";
    }
    return "unknown";
}

void hm_log(ModelInstance *comp, HmStatus status, const char *category, const char *fmt, ...) {
    char raw[1024], esc[2048];
    va_list ap;
    size_t i, j;
    if (comp == NULL || comp->emit == NULL) return;
    if (status == HM_OK && !comp->loggingOn) return;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof raw, fmt, ap);
    va_end(ap);
    /* the FMI 2 logger treats the message as a printf format: escape '%' */
    for (i = 0, j = 0; raw[i] != '\0' && j + 2 < sizeof esc; i++) {
        if (raw[i] == '%' && comp->fmiVersion == 2) esc[j++] = '%';
        esc[j++] = raw[i];
    }
    esc[j] = '\0';
    comp->emit(comp, status, category, esc);
}

double hm_bound(double x) {
    if (x >= HM_NO_BOUND) return INFINITY;
    if (x <= -HM_NO_BOUND) return -INFINITY;
    return x;
}

double hm_time_at(const ModelInstance *comp, int64_t n) {
    return comp->t0 + (double)n * model_dt(&comp->d);
}

bool hm_allowed(ModelInstance *comp, const char *fname, unsigned mask) {
    if (comp == NULL) return false;
    if (comp->state & mask) return true;
    hm_log(comp, HM_ERROR, "logStatusError", "%s must not be called in state %s", fname,
           state_name(comp->state));
    return false;
}

/* The start values of the model description (MODEL_STARTS), then the model's own
 * (model_start_values): the state of a new or reset instance. */
static void start_values(ModelData *d) {
    size_t s, j, k;
    for (s = 0; s < MODEL_NSTARTS; s++) {
        const HmStart *st = &MODEL_STARTS[s];
        for (j = 0; j < MODEL_NVARS; j++) {
            const HmVar *v = &MODEL_VARS[j];
            char *base = (char *)d + v->offset;
            if (v->vr != st->vr || (st->count != 1 && st->count != v->count)) continue;
            for (k = 0; k < v->count; k++) {
                const double x = st->values[st->count == 1 ? 0 : k];
                switch (v->type) {
                case VT_FLOAT64: ((double *)base)[k] = x; break;
                case VT_INT32:
                case VT_ENUM: ((int32_t *)base)[k] = (int32_t)x; break;
                case VT_BOOL: ((bool *)base)[k] = x != 0.0; break;
                }
            }
            break;
        }
    }
    model_start_values(d);
}

static HmStatus fail(ModelInstance *comp) {
    comp->state = ST_ERROR;
    return HM_ERROR;
}

ModelInstance *hm_instantiate(const char *instanceName, const char *token, int fmiVersion,
                              HmEmitFn emit, void *env, void *callbacks, bool loggingOn) {
    /* ModelData may be large (the controller): never on the stack, so allocate first */
    ModelInstance *comp = (ModelInstance *)calloc(1, sizeof *comp);
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : "?";
    if (comp == NULL) return NULL;
    comp->instanceName = (char *)malloc(strlen(name) + 1);
    if (comp->instanceName == NULL) {
        free(comp);
        return NULL;
    }
    strcpy(comp->instanceName, name);
    comp->fmiVersion = fmiVersion;
    comp->emit = emit;
    comp->env = env;
    comp->callbacks = callbacks;
    comp->loggingOn = loggingOn;
    comp->state = ST_INSTANTIATED;
    if (instanceName == NULL || instanceName[0] == '\0') {
        hm_log(comp, HM_ERROR, "logStatusError", "instanceName must be a non-empty string");
        goto refuse;
    }
    if (token == NULL || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "instantiation token / GUID must be %s, got %s (wrong model description?)",
               INSTANTIATION_TOKEN, token ? token : "NULL");
        goto refuse;
    }
    comp->t0 = 0.0;
    comp->nSteps = 0;
    comp->dirty = true;
    start_values(&comp->d);
    return comp;
refuse:
    free(comp->instanceName);
    free(comp); /* the caller frees the callbacks */
    return NULL;
}

void hm_free_instance(ModelInstance *comp) {
    if (comp == NULL) return;
    free(comp->callbacks);
    free(comp->instanceName);
    free(comp);
}

HmStatus hm_setup(ModelInstance *comp, double startTime, bool stopTimeDefined, double stopTime) {
    if (!isfinite(startTime)) {
        hm_log(comp, HM_ERROR, "logStatusError", "startTime must be a finite number [s], got %g",
               startTime);
        return fail(comp);
    }
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime)) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "stopTime must be a finite number >= startTime = %.17g s, got %.17g", startTime, stopTime);
        return fail(comp);
    }
    comp->t0 = startTime;
    comp->stopTimeDefined = stopTimeDefined;
    comp->stopTime = stopTimeDefined ? stopTime : 0.0;
    return HM_OK;
}

HmStatus hm_enter_init(ModelInstance *comp) {
    comp->state = ST_INIT_MODE;
    comp->dirty = true;
    return HM_OK;
}

HmStatus hm_exit_init(ModelInstance *comp) {
    if (model_check(comp) >= HM_ERROR) return fail(comp);
    model_initialize(comp);
    comp->nSteps = 0;
    comp->dirty = true;
    comp->state = ST_STEP_MODE;
    return HM_OK;
}

static HmStatus refresh(ModelInstance *comp) {
    HmStatus st;
    if (!comp->dirty) return HM_OK;
    if (comp->state == ST_INIT_MODE || comp->state == ST_INSTANTIATED) model_initialize(comp);
    if (comp->state & (ST_ERROR | ST_TERMINATED)) return HM_OK;
    st = model_outputs(comp);
    if (st >= HM_ERROR) return fail(comp);
    comp->dirty = false;
    return st;
}

HmStatus hm_do_step(ModelInstance *comp, double t, double h) {
    double dt = model_dt(&comp->d), tnow = hm_time_at(comp, comp->nSteps);
    long long m, i;
    HmStatus st;
    if (isfinite(h) && fabs(h) < HM_TIME_RTOL * dt) {
        /* the round-off remainder of a master's time sum (e.g. 1.95e-14 s as the final step of a
         * default experiment): no model step, time unchanged, OK */
        return HM_OK;
    }
    if (!(isfinite(h) && h > 0.0)) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "communicationStepSize must be a positive multiple of dt = %.17g s, got %.17g", dt, h);
        return fail(comp);
    }
    m = llround(h / dt);
    if (m < 1 || fabs((double)m * dt - h) > HM_TIME_RTOL * h || m > 1000000000LL) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "communicationStepSize must be a positive multiple of dt = %.17g s, got %.17g", dt, h);
        return fail(comp);
    }
    if (!isfinite(t) || fabs(t - tnow) > HM_TIME_RTOL * fmax(1.0, fabs(tnow)) + 1e-12 * dt) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "currentCommunicationPoint must be t0 + n*dt = %.17g s (n = %lld), got %.17g", tnow,
               (long long)comp->nSteps, t);
        return fail(comp);
    }
    if (comp->stopTimeDefined) {
        const double tend = hm_time_at(comp, comp->nSteps + m);
        if (tend > comp->stopTime + HM_TIME_RTOL * fmax(1.0, fabs(comp->stopTime))) {
            hm_log(comp, HM_ERROR, "logStatusError",
                   "doStep from %.17g s over %.17g s would end at %.17g s, after stopTime = %.17g s",
                   tnow, h, tend, comp->stopTime);
            return fail(comp);
        }
    }
    for (i = 0; i < m; i++) {
        st = refresh(comp);
        if (st >= HM_ERROR) return st;
        st = model_step(comp);
        if (st >= HM_ERROR) return fail(comp);
        comp->nSteps++;
        comp->dirty = true;
    }
    return HM_OK;
}

HmStatus hm_terminate(ModelInstance *comp) {
    comp->state = ST_TERMINATED;
    return HM_OK;
}

HmStatus hm_reset(ModelInstance *comp) {
    comp->state = ST_INSTANTIATED;
    comp->t0 = 0.0;
    comp->stopTimeDefined = false;
    comp->stopTime = 0.0;
    comp->nSteps = 0;
    comp->dirty = true;
    memset(&comp->d, 0, sizeof comp->d);
    start_values(&comp->d);
    return HM_OK;
}

/* ---- variable access --------------------------------------------------------------------- */

static size_t elem_size(const ModelInstance *comp, HmVarType type, bool api) {
    switch (type) {
    case VT_FLOAT64: return sizeof(double);
    case VT_INT32: return sizeof(int32_t);
    case VT_BOOL: return api ? (comp->fmiVersion == 2 ? sizeof(int) : sizeof(bool)) : sizeof(bool);
    case VT_ENUM: return (api && comp->fmiVersion == 3) ? sizeof(int64_t) : sizeof(int32_t);
    }
    return 1;
}

static const char *type_name(HmVarType t) {
    switch (t) {
    case VT_FLOAT64: return "Float64/Real";
    case VT_INT32: return "Int32/Integer";
    case VT_BOOL: return "Boolean";
    case VT_ENUM: return "Enumeration (Int64/Integer)";
    }
    return "unknown";
}

/* Finds the variable addressed by vr; *first is the first element addressed, *n the count.
 * *hint (in/out) is the table index to try first: consecutive references of one array then cost
 * one comparison each. */
static const HmVar *lookup(const ModelInstance *comp, unsigned vr, size_t *first, size_t *n, size_t *hint) {
    size_t k, j;
    for (j = 0; j < MODEL_NVARS; j++) {
        const HmVar *v;
        k = (*hint + j) % MODEL_NVARS;
        v = &MODEL_VARS[k];
        if (comp->fmiVersion == 3) {
            if (v->vr == vr) {
                *first = 0;
                *n = v->count;
                *hint = k;
                return v;
            }
        } else if (vr >= v->vr && vr < v->vr + v->count) {
            *first = vr - v->vr;
            *n = 1;
            *hint = k;
            return v;
        }
    }
    return NULL;
}

static void *slot(ModelInstance *comp, const HmVar *v, size_t i) {
    return (char *)&comp->d + v->offset + i * elem_size(comp, v->type, false);
}

/* Resolves and type-checks all references; returns the total number of values addressed. */
static HmStatus resolve(ModelInstance *comp, const char *fname, HmVarType type, const unsigned vr[],
                        size_t nvr, size_t nValues) {
    size_t k, first, n, total = 0, hint = 0;
    if (nvr > 0 && vr == NULL) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s: valueReferences is NULL", fname);
        return HM_ERROR;
    }
    for (k = 0; k < nvr; k++) {
        const HmVar *v = lookup(comp, vr[k], &first, &n, &hint);
        if (v == NULL) {
            hm_log(comp, HM_ERROR, "logStatusError", "%s: unknown value reference %u", fname, vr[k]);
            return HM_ERROR;
        }
        /* FMI 2 accesses an enumeration as Integer */
        if (v->type != type && !(comp->fmiVersion == 2 && v->type == VT_ENUM && type == VT_INT32)) {
            hm_log(comp, HM_ERROR, "logStatusError", "%s: variable %s (vr %u) is of type %s, not %s",
                   fname, v->name, vr[k], type_name(v->type), type_name(type));
            return HM_ERROR;
        }
        total += n;
    }
    if (total != nValues) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "%s: the value references address %zu values, got nValues = %zu", fname, total,
               nValues);
        return HM_ERROR;
    }
    return HM_OK;
}

HmStatus hm_get(ModelInstance *comp, const char *fname, HmVarType type, const unsigned vr[],
                size_t nvr, void *values, size_t nValues) {
    size_t k, i, first, n, pos = 0, es = elem_size(comp, type, true), hint = 0;
    HmStatus st;
    if (resolve(comp, fname, type, vr, nvr, nValues) != HM_OK) return HM_ERROR;
    if (nValues > 0 && values == NULL) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s: values is NULL", fname);
        return HM_ERROR;
    }
    st = refresh(comp);
    if (st >= HM_ERROR) return st;
    for (k = 0; k < nvr; k++) {
        const HmVar *v = lookup(comp, vr[k], &first, &n, &hint);
        for (i = first; i < first + n; i++, pos++) {
            char *dst = (char *)values + pos * es;
            if (v->kind == VK_TIME) {
                double t = hm_time_at(comp, comp->nSteps);
                memcpy(dst, &t, sizeof t);
            } else if (v->type == VT_ENUM && comp->fmiVersion == 3) {
                int32_t x;
                int64_t y;
                memcpy(&x, slot(comp, v, i), sizeof x);
                y = x;
                memcpy(dst, &y, sizeof y);
            } else if (type == VT_BOOL) {
                bool b = *(bool *)slot(comp, v, i);
                if (comp->fmiVersion == 2) {
                    int iv = b ? 1 : 0;
                    memcpy(dst, &iv, sizeof iv);
                } else {
                    memcpy(dst, &b, sizeof b);
                }
            } else {
                memcpy(dst, slot(comp, v, i), es);
            }
        }
    }
    return st;
}

static bool settable(ModelInstance *comp, const char *fname, const HmVar *v) {
    switch (v->kind) {
    case VK_TIME:
    case VK_OUTPUT:
        hm_log(comp, HM_ERROR, "logStatusError", "%s: variable %s is an output and cannot be set",
               fname, v->name);
        return false;
    case VK_PARAM:
        if (comp->state & (ST_INSTANTIATED | ST_INIT_MODE)) return true;
        hm_log(comp, HM_ERROR, "logStatusError",
               "%s: %s is a fixed parameter; it can be set only before exitInitializationMode "
               "(state %s)", fname, v->name, state_name(comp->state));
        return false;
    case VK_INPUT:
        if (comp->state & (ST_INSTANTIATED | ST_INIT_MODE | ST_STEP_MODE)) return true;
        hm_log(comp, HM_ERROR, "logStatusError", "%s: input %s cannot be set in state %s", fname,
               v->name, state_name(comp->state));
        return false;
    }
    return false;
}

static void label_of(const HmVar *v, size_t i, char *label, size_t len) {
    if (v->count > 1) snprintf(label, len, "%s[%zu]", v->name, i + 1);
    else snprintf(label, len, "%s", v->name);
}

static bool value_ok(ModelInstance *comp, const char *fname, const HmVar *v, size_t i,
                     const char *src) {
    char label[160];
    if (v->type == VT_FLOAT64) {
        double x;
        memcpy(&x, src, sizeof x);
        if (isnan(x) || (isinf(x) && !(v->flags & VF_ALLOW_INF))) {
            label_of(v, i, label, sizeof label);
            hm_log(comp, HM_ERROR, "logStatusError", "%s: %s must be a finite number in [%g, %g], got %g",
                   fname, label, v->min, v->max, x);
            return false;
        }
        if (x < v->min || x > v->max) {
            label_of(v, i, label, sizeof label);
            hm_log(comp, HM_ERROR, "logStatusError", "%s: %s must lie in [%g, %g], got %.17g", fname,
                   label, v->min, v->max, x);
            return false;
        }
    } else if (v->type == VT_ENUM) {
        int64_t x;
        if (comp->fmiVersion == 3) {
            memcpy(&x, src, sizeof x);
        } else {
            int32_t y;
            memcpy(&y, src, sizeof y);
            x = y;
        }
        if ((double)x < v->min || (double)x > v->max) {
            label_of(v, i, label, sizeof label);
            hm_log(comp, HM_ERROR, "logStatusError",
                   "%s: %s must be an integer in [%g, %g] (an enumeration code), got %lld", fname, label, v->min,
                   v->max, (long long)x);
            return false;
        }
    } else if (v->type == VT_INT32) {
        int32_t x;
        memcpy(&x, src, sizeof x);
        if ((double)x < v->min || (double)x > v->max) {
            label_of(v, i, label, sizeof label);
            hm_log(comp, HM_ERROR, "logStatusError", "%s: %s must be an integer in [%g, %g], got %d",
                   fname, label, v->min, v->max, (int)x);
            return false;
        }
    }
    return true;
}

HmStatus hm_set(ModelInstance *comp, const char *fname, HmVarType type, const unsigned vr[],
                size_t nvr, const void *values, size_t nValues) {
    size_t k, i, first, n, pos, es = elem_size(comp, type, true), hint = 0;
    if (resolve(comp, fname, type, vr, nvr, nValues) != HM_OK) return fail(comp);
    if (nValues > 0 && values == NULL) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s: values is NULL", fname);
        return fail(comp);
    }
    /* validate everything first, so that a refused call changes nothing */
    for (k = 0, pos = 0; k < nvr; k++) {
        const HmVar *v = lookup(comp, vr[k], &first, &n, &hint);
        if (!settable(comp, fname, v)) return fail(comp);
        for (i = first; i < first + n; i++, pos++)
            if (!value_ok(comp, fname, v, i, (const char *)values + pos * es)) return fail(comp);
    }
    for (k = 0, pos = 0; k < nvr; k++) {
        const HmVar *v = lookup(comp, vr[k], &first, &n, &hint);
        for (i = first; i < first + n; i++, pos++) {
            const char *src = (const char *)values + pos * es;
            if (type == VT_BOOL) {
                bool b;
                if (comp->fmiVersion == 2) {
                    int iv;
                    memcpy(&iv, src, sizeof iv);
                    b = iv != 0;
                } else {
                    unsigned char c;
                    memcpy(&c, src, 1);
                    b = c != 0;
                }
                *(bool *)slot(comp, v, i) = b;
            } else if (v->type == VT_ENUM && comp->fmiVersion == 3) {
                int64_t x;
                int32_t y;
                memcpy(&x, src, sizeof x);
                y = (int32_t)x; /* range-checked above (the table's bounds are int32) */
                memcpy(slot(comp, v, i), &y, sizeof y);
            } else {
                memcpy(slot(comp, v, i), src, es);
            }
        }
    }
    comp->dirty = true;
    return HM_OK;
}

/* ---- FMU states -------------------------------------------------------------------------- */

static uint64_t fnv1a(uint64_t h, const unsigned char *p, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) h = (h ^ p[i]) * 1099511628211ULL;
    return h;
}

/* The snapshot layout of this build: FNV-1a of the model, the version and the sizes that fix it. */
static uint64_t layout_id(void) {
    static const char id[] = HM_STR(MODEL_IDENTIFIER) "|" INSTANTIATION_TOKEN;
    const uint16_t one = 1;
    uint64_t probe[6];
    probe[0] = HM_SNAPSHOT_VERSION;
    probe[1] = sizeof(ModelData);
    probe[2] = sizeof(HmSnapshot);
    probe[3] = offsetof(HmSnapshot, d);
    probe[4] = sizeof(void *);
    probe[5] = *(const unsigned char *)&one; /* byte order */
    return fnv1a(fnv1a(1469598103934665603ULL, (const unsigned char *)id, sizeof id - 1),
                 (const unsigned char *)probe, sizeof probe);
}

/* FNV-1a of the snapshot's bytes except the checksum field (in place: a snapshot may be large). */
static uint64_t checksum(const HmSnapshot *s) {
    const unsigned char *p = (const unsigned char *)s;
    size_t off = offsetof(HmSnapshot, checksum), end = off + sizeof s->checksum;
    uint64_t h = fnv1a(1469598103934665603ULL, p, off);
    return fnv1a(h, p + end, sizeof *s - end);
}

HmStatus hm_get_state(ModelInstance *comp, HmSnapshot **state) {
    HmSnapshot *s;
    if (state == NULL) {
        hm_log(comp, HM_ERROR, "logStatusError", "getFMUState: FMUState pointer is NULL");
        return HM_ERROR;
    }
    s = *state;
    if (s == NULL) {
        s = (HmSnapshot *)calloc(1, sizeof *s);
        if (s == NULL) {
            hm_log(comp, HM_ERROR, "logStatusError", "getFMUState: out of memory");
            return HM_ERROR;
        }
    } else if (s->magic != HM_SNAPSHOT_MAGIC) {
        hm_log(comp, HM_ERROR, "logStatusError", "getFMUState: not a state of this FMU");
        return HM_ERROR;
    }
    s->magic = HM_SNAPSHOT_MAGIC;
    s->size = (uint32_t)sizeof *s;
    s->layout = layout_id();
    s->state = comp->state;
    s->nSteps = comp->nSteps;
    s->t0 = comp->t0;
    s->stopTimeDefined = comp->stopTimeDefined;
    s->stopTime = comp->stopTime;
    s->dirty = comp->dirty;
    memcpy(&s->d, &comp->d, sizeof s->d);
    s->checksum = checksum(s);
    *state = s;
    return HM_OK;
}

static bool snapshot_ok(ModelInstance *comp, const HmSnapshot *s, const char *fname) {
    if (s == NULL || s->magic != HM_SNAPSHOT_MAGIC || s->size != sizeof *s || s->checksum != checksum(s)) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s: not a state of this FMU", fname);
        return false;
    }
    if (s->layout != layout_id()) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "%s: the state was saved by another build of this FMU (layout %016llx, this build %016llx)",
               fname, (unsigned long long)s->layout, (unsigned long long)layout_id());
        return false;
    }
    if (!(s->state & (ST_INSTANTIATED | ST_INIT_MODE | ST_STEP_MODE | ST_TERMINATED))) {
        hm_log(comp, HM_ERROR, "logStatusError", "%s: the state was saved in state %s", fname,
               state_name(s->state));
        return false;
    }
    return true;
}

HmStatus hm_set_state(ModelInstance *comp, const HmSnapshot *s) {
    if (!snapshot_ok(comp, s, "setFMUState")) return HM_ERROR;
    comp->state = s->state;
    comp->nSteps = s->nSteps;
    comp->t0 = s->t0;
    comp->stopTimeDefined = s->stopTimeDefined;
    comp->stopTime = s->stopTime;
    comp->dirty = s->dirty;
    memcpy(&comp->d, &s->d, sizeof comp->d);
    return HM_OK;
}

HmStatus hm_free_state(ModelInstance *comp, HmSnapshot **state) {
    (void)comp;
    if (state == NULL || *state == NULL) return HM_OK;
    free(*state);
    *state = NULL;
    return HM_OK;
}

size_t hm_serialized_size(void) { return sizeof(HmSnapshot); }

HmStatus hm_serialize(ModelInstance *comp, const HmSnapshot *s, unsigned char *buf, size_t size) {
    if (!snapshot_ok(comp, s, "serializeFMUState")) return HM_ERROR;
    if (buf == NULL || size != sizeof *s) {
        hm_log(comp, HM_ERROR, "logStatusError", "serializeFMUState: size must be %zu bytes, got %zu",
               sizeof *s, size);
        return HM_ERROR;
    }
    memcpy(buf, s, sizeof *s);
    return HM_OK;
}

HmStatus hm_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size, HmSnapshot **state) {
    HmSnapshot *tmp;
    if (buf == NULL || size != sizeof *tmp || state == NULL) {
        hm_log(comp, HM_ERROR, "logStatusError",
               "deserializeFMUState: size must be %zu bytes, got %zu", sizeof *tmp, size);
        return HM_ERROR;
    }
    tmp = (HmSnapshot *)malloc(sizeof *tmp);
    if (tmp == NULL) return HM_ERROR;
    memcpy(tmp, buf, sizeof *tmp);
    if (!snapshot_ok(comp, tmp, "deserializeFMUState")) {
        free(tmp);
        return HM_ERROR;
    }
    if (*state != NULL) {
        memcpy(*state, tmp, sizeof *tmp);
        free(tmp);
    } else {
        *state = tmp;
    }
    return HM_OK;
}
