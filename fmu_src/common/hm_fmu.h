/* hm_fmu.h -- the model interface of the shared FMI glue (one copy for all models).
 *
 * Each model folder provides config.h (MODEL_IDENTIFIER, INSTANTIATION_TOKEN, the value-reference
 * enum in XML order and the flat ModelData struct) and model.c (the variable table, the states'
 * start values, the consistency check, the initialisation and one fixed step); the start values
 * of the parameters and inputs are the model description's, compiled from it by the build
 * (MODEL_STARTS below). The glue (hm_fmu.c,
 * fmi2Functions.c, fmi3Functions.c) implements the FMI 2.0 and FMI 3.0 co-simulation APIs on top:
 * a state mask per API function (an illegal call sequence is logged and refused), generic
 * get/set with range checks from the variable table, time t = t0 + n*dt from an integer step
 * count (a communication step of round-off size is a no-op; none passes a defined stop time, as
 * FMI 2.0 section 2.1.6 requires), and FMU-state copies (ModelData holds no pointers, so a state is a plain copy).
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#ifndef HM_FMU_H
#define HM_FMU_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "config.h"

/* Relative tolerance on communication points and step sizes (they are sums of doubles). */
#define HM_TIME_RTOL 1e-9

/* Status codes: numerically equal to fmi2Status and fmi3Status. */
typedef enum { HM_OK = 0, HM_WARNING = 1, HM_DISCARD = 2, HM_ERROR = 3, HM_FATAL = 4 } HmStatus;

/* Model states (bits), after Reference-FMUs. */
typedef enum {
    ST_START_END = 1u << 0,
    ST_INSTANTIATED = 1u << 1,
    ST_INIT_MODE = 1u << 2,
    ST_STEP_MODE = 1u << 3,
    ST_TERMINATED = 1u << 4,
    ST_ERROR = 1u << 5,
    ST_FATAL = 1u << 6
} HmState;

#define ST_ANY (ST_INSTANTIATED | ST_INIT_MODE | ST_STEP_MODE | ST_TERMINATED | ST_ERROR)

/* Variable types and kinds of the variable table. VT_ENUM (a mode code declared as an
 * enumeration type in the model description) is stored as int32_t and accessed as FMI 2 Integer
 * (fmi2Get/SetInteger) or FMI 3 Int64 (fmi3Get/SetInt64, as FMI 3.0 prescribes for enumerations). */
typedef enum { VT_FLOAT64, VT_INT32, VT_BOOL, VT_ENUM } HmVarType;
typedef enum {
    VK_TIME,      /* the independent variable (read only) */
    VK_PARAM,     /* fixed parameter: set before exitInitializationMode */
    VK_INPUT,     /* input: set in any mode before a step */
    VK_OUTPUT     /* output or local: read only */
} HmVarKind;

#define VF_ALLOW_INF 1u /* a Float64 parameter that may be +-inf (a bound switched off) */

/* A bound (or count) switched off: |value| >= HM_NO_BOUND means +-inf. The model descriptions
 * give such parameters the finite start value -HM_NO_BOUND or HM_NO_BOUND, because importers log
 * or cannot parse infinite start values (libcosim's SSP parser); setting +-inf is accepted too. */
#define HM_NO_BOUND 1e9

typedef struct {
    unsigned vr;          /* value reference (FMI 2: first element of an array) */
    const char *name;     /* name as in the model description */
    HmVarType type;
    HmVarKind kind;
    size_t offset;        /* offsetof(ModelData, field) */
    size_t count;         /* number of elements (1 for scalars) */
    double min, max;      /* admissible range of Float64/Int32 values */
    unsigned flags;
} HmVar;

struct ModelInstance;
typedef void (*HmEmitFn)(struct ModelInstance *comp, HmStatus status, const char *category,
                         const char *message);

typedef struct ModelInstance {
    char *instanceName;
    int fmiVersion;          /* 2 or 3 */
    HmState state;
    bool loggingOn;
    HmEmitFn emit;           /* forwards a log message to the importer's callback */
    void *env;               /* importer's environment pointer */
    void *callbacks;         /* FMI 2: copy of fmi2CallbackFunctions */
    double t0;               /* start time [s] */
    bool stopTimeDefined;    /* the importer defined a stop time: doStep never passes it */
    double stopTime;         /* stop time [s] (when stopTimeDefined) */
    int64_t nSteps;          /* fixed model steps done since t0 */
    bool dirty;              /* a value was set since the last computation */
    ModelData d;             /* everything else: parameters, inputs, outputs, states */
} ModelInstance;

/* The start value(s) of one variable as its model description gives them: count values, or one
 * value for all elements of an array. */
typedef struct {
    unsigned vr;          /* value reference (FMI 2: first element of an array) */
    size_t count;         /* number of values (1, or the array's element count) */
    const double *values; /* Booleans as 0 / 1, enumerations and integers exactly */
} HmStart;

/* --- the model interface (implemented in each model's model.c) --------------------------- */
extern const HmVar MODEL_VARS[];
extern const size_t MODEL_NVARS;
/* The start values of the model description, one entry per variable that has any: generated
 * from modelDescription.xml by the build (hm_controller.fmu.build, start_values.c in the FMU's
 * sources), so that the binary and its description cannot disagree. The glue sets them, then
 * calls model_start_values. */
extern const HmStart MODEL_STARTS[];
extern const size_t MODEL_NSTARTS;
/* The values the model description gives no start value (states, outputs, values derived from
 * the parameters), called after MODEL_STARTS are set. */
void model_start_values(ModelData *d);
/* Cross-variable checks (each scalar is range-checked on set); logs and returns HM_ERROR. */
HmStatus model_check(ModelInstance *comp);
/* States and outputs at t0 from the parameters and inputs (called at exitInitializationMode,
 * and on get during initialisation); must be free of UB for any values the table admits. */
void model_initialize(ModelInstance *comp);
/* Fixed model step dt [s]. */
double model_dt(const ModelData *d);
/* Outputs at the current step from the inputs (direct feedthrough; may be empty). */
HmStatus model_outputs(ModelInstance *comp);
/* Advance by one step dt from step comp->nSteps (the glue increments nSteps afterwards). */
HmStatus model_step(ModelInstance *comp);

/* --- services of the glue ------------------------------------------------------------------ */
void hm_log(ModelInstance *comp, HmStatus status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
/* x, or +-inf where |x| >= HM_NO_BOUND (a bound switched off). */
double hm_bound(double x);
/* Time [s] of step n: t0 + n*dt. */
double hm_time_at(const ModelInstance *comp, int64_t n);
/* Checks that a function may be called in the current state; logs and refuses otherwise. */
bool hm_allowed(ModelInstance *comp, const char *fname, unsigned mask);

ModelInstance *hm_instantiate(const char *instanceName, const char *token, int fmiVersion,
                              HmEmitFn emit, void *env, void *callbacks, bool loggingOn);
void hm_free_instance(ModelInstance *comp);
/* setupExperiment (FMI 2) / the experiment of enterInitializationMode (FMI 3). */
HmStatus hm_setup(ModelInstance *comp, double startTime, bool stopTimeDefined, double stopTime);
HmStatus hm_enter_init(ModelInstance *comp);
HmStatus hm_exit_init(ModelInstance *comp);
/* doStep from t over h: h must be within relative HM_TIME_RTOL of a positive multiple m of dt
 * (m model steps are done); |h| < HM_TIME_RTOL*dt is the round-off remainder of a master's time
 * sum and a no-op (OK, time unchanged); a step past a defined stopTime is refused. */
HmStatus hm_do_step(ModelInstance *comp, double t, double h);
HmStatus hm_terminate(ModelInstance *comp);
HmStatus hm_reset(ModelInstance *comp);

/* Generic get/set through the variable table. FMI 2 addresses array elements by vr + i
 * (one value per reference); FMI 3 addresses a whole array by its vr. */
HmStatus hm_get(ModelInstance *comp, const char *fname, HmVarType type, const unsigned vr[],
                size_t nvr, void *values, size_t nValues);
HmStatus hm_set(ModelInstance *comp, const char *fname, HmVarType type, const unsigned vr[],
                size_t nvr, const void *values, size_t nValues);

/* FMU state: an opaque copy of the dynamic part of an instance. */
typedef struct HmSnapshot HmSnapshot;
HmStatus hm_get_state(ModelInstance *comp, HmSnapshot **state);
HmStatus hm_set_state(ModelInstance *comp, const HmSnapshot *state);
HmStatus hm_free_state(ModelInstance *comp, HmSnapshot **state);
size_t hm_serialized_size(void);
HmStatus hm_serialize(ModelInstance *comp, const HmSnapshot *state, unsigned char *buf, size_t size);
HmStatus hm_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size, HmSnapshot **state);

/* Element access helpers for model.c. */
#define HM_FIELD(field) offsetof(ModelData, field)
#define HM_COUNT(field) (sizeof(((ModelData *)0)->field) / sizeof(((ModelData *)0)->field[0]))

#endif /* HM_FMU_H */
