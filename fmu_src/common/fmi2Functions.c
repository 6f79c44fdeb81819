/* fmi2Functions.c -- the FMI 2.0 co-simulation API on top of the model interface (hm_fmu.h).
 * Model-exchange functions exist (importers bind every symbol) and refuse with fmi2Error.
 *
 * SPDX-License-Identifier: BSD-3-Clause
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hm_fmu.h"

static void emit2(ModelInstance *comp, HmStatus status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)comp->callbacks;
    if (cb == NULL || cb->logger == NULL) return;
    cb->logger(cb->componentEnvironment, comp->instanceName, (fmi2Status)status, category, message);
}

#define COMP ((ModelInstance *)c)
#define CHECK(fname, mask)                                    \
    do {                                                      \
        if (c == NULL) return fmi2Error;                      \
        if (!hm_allowed(COMP, fname, (mask))) return fmi2Error; \
    } while (0)

#define MASK_GET (ST_INIT_MODE | ST_STEP_MODE | ST_TERMINATED | ST_ERROR)
#define MASK_SET (ST_INSTANTIATED | ST_INIT_MODE | ST_STEP_MODE)
#define MASK_STATE (ST_INSTANTIATED | ST_INIT_MODE | ST_STEP_MODE | ST_TERMINATED | ST_ERROR)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK("fmi2SetDebugLogging", ST_ANY);
    COMP->loggingOn = loggingOn != 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackFunctions *cb;
    ModelInstance *comp;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    cb = (fmi2CallbackFunctions *)malloc(sizeof *cb);
    if (cb == NULL) return NULL;
    memcpy(cb, functions, sizeof *cb);
    if (fmuType != fmi2CoSimulation) {
        if (cb->logger)
            cb->logger(cb->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                       "logStatusError", "this FMU supports co-simulation only (fmuType must be fmi2CoSimulation)");
        free(cb);
        return NULL;
    }
    comp = hm_instantiate(instanceName, fmuGUID, 2, emit2, cb->componentEnvironment, cb, loggingOn != 0);
    if (comp == NULL) free(cb);
    return comp;
}

void fmi2FreeInstance(fmi2Component c) { hm_free_instance(COMP); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    CHECK("fmi2SetupExperiment", ST_INSTANTIATED);
    return (fmi2Status)hm_setup(COMP, startTime, stopTimeDefined != fmi2False, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK("fmi2EnterInitializationMode", ST_INSTANTIATED);
    return (fmi2Status)hm_enter_init(COMP);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK("fmi2ExitInitializationMode", ST_INIT_MODE);
    return (fmi2Status)hm_exit_init(COMP);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK("fmi2Terminate", ST_STEP_MODE | ST_ERROR);
    return (fmi2Status)hm_terminate(COMP);
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK("fmi2Reset", ST_ANY);
    return (fmi2Status)hm_reset(COMP);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK("fmi2GetReal", MASK_GET);
    return (fmi2Status)hm_get(COMP, "fmi2GetReal", VT_FLOAT64, vr, nvr, value, nvr);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK("fmi2GetInteger", MASK_GET);
    return (fmi2Status)hm_get(COMP, "fmi2GetInteger", VT_INT32, vr, nvr, value, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    CHECK("fmi2GetBoolean", MASK_GET);
    return (fmi2Status)hm_get(COMP, "fmi2GetBoolean", VT_BOOL, vr, nvr, value, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    CHECK("fmi2GetString", MASK_GET);
    if (nvr == 0) return fmi2OK;
    hm_log(COMP, HM_ERROR, "logStatusError", "fmi2GetString: this FMU has no String variables");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK("fmi2SetReal", MASK_SET);
    return (fmi2Status)hm_set(COMP, "fmi2SetReal", VT_FLOAT64, vr, nvr, value, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    CHECK("fmi2SetInteger", MASK_SET);
    return (fmi2Status)hm_set(COMP, "fmi2SetInteger", VT_INT32, vr, nvr, value, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    CHECK("fmi2SetBoolean", MASK_SET);
    return (fmi2Status)hm_set(COMP, "fmi2SetBoolean", VT_BOOL, vr, nvr, value, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    CHECK("fmi2SetString", MASK_SET);
    if (nvr == 0) return fmi2OK;
    hm_log(COMP, HM_ERROR, "logStatusError", "fmi2SetString: this FMU has no String variables");
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2GetFMUstate", MASK_STATE);
    return (fmi2Status)hm_get_state(COMP, (HmSnapshot **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK("fmi2SetFMUstate", MASK_STATE);
    return (fmi2Status)hm_set_state(COMP, (const HmSnapshot *)FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK("fmi2FreeFMUstate", MASK_STATE);
    return (fmi2Status)hm_free_state(COMP, (HmSnapshot **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK("fmi2SerializedFMUstateSize", MASK_STATE);
    if (size == NULL) return fmi2Error;
    *size = hm_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    CHECK("fmi2SerializeFMUstate", MASK_STATE);
    return (fmi2Status)hm_serialize(COMP, (const HmSnapshot *)FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK("fmi2DeSerializeFMUstate", MASK_STATE);
    return (fmi2Status)hm_deserialize(COMP, (const unsigned char *)serializedState, size, (HmSnapshot **)FMUstate);
}

static fmi2Status unsupported(fmi2Component c, const char *fname) {
    if (c == NULL) return fmi2Error;
    hm_log(COMP, HM_ERROR, "logStatusError", "%s is not supported by this co-simulation FMU", fname);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- model exchange: not provided ---- */
fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    (void)eventInfo;
    return unsupported(c, "fmi2NewDiscreteStates");
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return unsupported(c, "fmi2EnterContinuousTimeMode"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(c, "fmi2CompletedIntegratorStep");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return unsupported(c, "fmi2SetTime");
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return unsupported(c, "fmi2SetContinuousStates");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    return unsupported(c, "fmi2GetDerivatives");
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    return unsupported(c, "fmi2GetEventIndicators");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return unsupported(c, "fmi2GetContinuousStates");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---- co-simulation ---- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK("fmi2DoStep", ST_STEP_MODE);
    return (fmi2Status)hm_do_step(COMP, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK("fmi2GetRealStatus", MASK_GET);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = hm_time_at(COMP, COMP->nSteps);
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus (other than fmi2LastSuccessfulTime)");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
