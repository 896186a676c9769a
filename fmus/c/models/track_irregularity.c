/* TrackIrregularity: the track input as a native FMU.

   What fmus/adapters/track_irregularity_fmu.py does over cosim/track, in C over the C track
   library (fmus/c/track, equal to cosim/track): build reads every parameter of
   cosim/track/parameters.py (the generated TRACK_PARAMETERS table, each mapped by its name to
   the FMU variable of the generated interface) and makes the track with the experiment's stop
   time and the FMU's resources folder (a relative profile_file is looked up there first, as
   track_from_parameters does); the outputs are the track at the communication point, a
   function of time alone, so a step does nothing and there is no internal state. A reset
   instance keeps its last track for a build with the same parameters (KeptTrack). */
#include <stdlib.h>
#include <string.h>

#include "fmu_guid.h"
#include "fmu_runtime.h"
#include "track_irregularity_interface.h"
#include "track_lib.h"

/* What fixes a track: the parameters and the experiment's stop time. A track read from a file
   (profile_file set) is never kept: the file may change between two builds. */
typedef struct {
    TrackLibParams params;   /* profile_file NULL */
    double stop_time_s;
    int stop_time_defined;
} TrackKey;

typedef struct {
    TrackLib *track;
    TrackKey key;
    int keepable;                              /* no profile file: the key fixes the track */
    size_t output_reals[TRACK_OUTPUT_COUNT];   /* the index of each output of track_lib_outputs */
} Track;

/* The track of the last build, kept over fmi2Reset (inst->model_kept): an instance a study runs
   again with the same parameters and stop time (the passive and the active runs of one track
   condition, on FMUs reused from run to run) takes it instead of synthesizing the same profile
   again (tens of milliseconds for a spectrum's 2^19-sample period). It holds what the last run
   held, no more: one track, freed when a build needs another one and at fmi2FreeInstance. */
typedef struct {
    TrackKey key;
    TrackLib *track;
} KeptTrack;

/* The FMU variable named `name` of `type`, or NULL. */
static const VariableInfo *variable_named(const char *name, VariableType type)
{
    for (size_t i = 0; i < TRACK_IRREGULARITY_N_VARIABLES; i++)
        if (track_irregularity_variables[i].type == type && strcmp(track_irregularity_variables[i].name, name) == 0)
            return &track_irregularity_variables[i];
    return NULL;
}

/* Two keys alike, field by field (each value bit for bit: the track of 0.0 and of -0.0 may be
   the same, a miss costs only the synthesis). */
static int same_key(const TrackKey *a, const TrackKey *b)
{
    for (int i = 0; i < TRACK_PARAMETER_COUNT; i++) {
        const TrackParameter *p = &TRACK_PARAMETERS[i];
        const char *x = (const char *)&a->params + p->offset, *y = (const char *)&b->params + p->offset;
        if (p->type == TRACK_PARAMETER_INTEGER ? memcmp(x, y, sizeof(int)) != 0
            : p->type == TRACK_PARAMETER_REAL ? memcmp(x, y, sizeof(double)) != 0
            : 0)   /* the string, profile_file, is NULL in every key */
            return 0;
    }
    return memcmp(&a->stop_time_s, &b->stop_time_s, sizeof(double)) == 0 && a->stop_time_defined == b->stop_time_defined;
}

static void track_release_kept(FmuInstance *inst)
{
    KeptTrack *kept = inst->model_kept;
    if (kept != NULL)
        track_lib_free(kept->track);
    free(kept);
    inst->model_kept = NULL;
}

/* The kept track, taken out of the instance's keeping, if it is `key`'s (NULL: no key, a track
   read from a file); else NULL, and a kept track of another key is freed: a build holds one
   track at a time. */
static TrackLib *take_kept(FmuInstance *inst, const TrackKey *key)
{
    KeptTrack *kept = inst->model_kept;
    TrackLib *track;
    if (kept == NULL)
        return NULL;
    track = kept->track;
    kept->track = NULL;
    if (track != NULL && key != NULL && same_key(&kept->key, key))
        return track;
    track_lib_free(track);
    return NULL;
}

static void track_release(FmuInstance *inst)
{
    Track *t = inst->model_data;
    if (t != NULL && t->track != NULL && t->keepable) {
        KeptTrack *kept = inst->model_kept != NULL ? inst->model_kept : calloc(1, sizeof *kept);
        if (kept != NULL) {   /* out of memory: the track is made again next time */
            track_lib_free(kept->track);   /* NULL after a build, which takes it */
            kept->key = t->key;
            kept->track = t->track;
            inst->model_kept = kept;
            t->track = NULL;
        }
    }
    if (t != NULL)
        track_lib_free(t->track);
    free(t);
    inst->model_data = NULL;
}

static const VariableType PARAMETER_TYPES[] = {
    [TRACK_PARAMETER_INTEGER] = VAR_INTEGER, [TRACK_PARAMETER_REAL] = VAR_REAL, [TRACK_PARAMETER_STRING] = VAR_STRING};

static FmuStatus track_build(FmuInstance *inst)
{
    TrackLibParams params;
    char error[1024];
    track_lib_params_default(&params);
    for (int i = 0; i < TRACK_PARAMETER_COUNT; i++) {
        const TrackParameter *p = &TRACK_PARAMETERS[i];
        const VariableInfo *v = variable_named(p->name, PARAMETER_TYPES[p->type]);
        char *field = (char *)&params + p->offset;
        if (v == NULL) {   /* the generated interface and library tables come from one checkout */
            fmu_log_error(inst, "the track parameter %s has no FMU variable (regenerate fmus/c/generated)", p->name);
            return FMU_ERROR;
        }
        if (p->type == TRACK_PARAMETER_INTEGER)
            memcpy(field, &inst->integers[v->index], sizeof(int));
        else if (p->type == TRACK_PARAMETER_REAL)
            memcpy(field, &inst->reals[v->index], sizeof(double));
        else
            memcpy(field, &inst->strings[v->index], sizeof(const char *));
    }
    Track *t = calloc(1, sizeof *t);
    if (t == NULL) {
        fmu_log_error(inst, "fmi2ExitInitializationMode: out of memory");
        return FMU_ERROR;
    }
    inst->model_data = t;
    for (int k = 0; k < TRACK_OUTPUT_COUNT; k++) {
        const VariableInfo *v = variable_named(TRACK_OUTPUT_NAMES[k], VAR_REAL);
        if (v == NULL || v->causality != CAUSALITY_OUTPUT) {
            fmu_log_error(inst, "the track output %s is not an output of the FMU (regenerate fmus/c/generated)",
                          TRACK_OUTPUT_NAMES[k]);
            return FMU_ERROR;
        }
        t->output_reals[k] = v->index;
    }
    t->keepable = params.profile_file == NULL || params.profile_file[0] == '\0';
    t->key.params = params;
    t->key.params.profile_file = NULL;
    t->key.stop_time_s = inst->stop_time_defined ? inst->stop_time : 0.0;
    t->key.stop_time_defined = inst->stop_time_defined;
    t->track = take_kept(inst, t->keepable ? &t->key : NULL);
    if (t->track == NULL)
        t->track = track_lib_new(&params, inst->stop_time, inst->stop_time_defined, inst->resources_dir, error,
                                 sizeof error);
    if (t->track == NULL) {
        fmu_log_error(inst, "%s", error);
        return FMU_ERROR;
    }
    return FMU_OK;
}

static FmuStatus track_outputs(FmuInstance *inst)
{
    Track *t = inst->model_data;
    double out[TRACK_OUTPUT_COUNT];
    char error[1024];
    if (track_lib_outputs(t->track, inst->time, out, error, sizeof error) != 0) {
        fmu_log_error(inst, "%s", error);
        return FMU_ERROR;
    }
    for (int k = 0; k < TRACK_OUTPUT_COUNT; k++)
        inst->reals[t->output_reals[k]] = out[k];
    return FMU_OK;
}

static FmuStatus track_step(FmuInstance *inst, double h, const double *derivatives, const unsigned char *given)
{
    (void)inst;
    (void)h;
    (void)derivatives;
    (void)given;   /* the outputs are a function of time alone */
    return FMU_OK;
}

static size_t track_internal_size(const FmuInstance *inst)
{
    (void)inst;
    return 0;
}

static void track_get_internal(const FmuInstance *inst, double *values)
{
    (void)inst;
    (void)values;
}

static void track_set_internal(FmuInstance *inst, const double *values)
{
    (void)inst;
    (void)values;
}

const ModelDefinition fmu_model_definition = {
    .model_identifier = "TrackIrregularity",
    .guid = FMU_GUID,
    .variables = track_irregularity_variables,
    .n_variables = TRACK_IRREGULARITY_N_VARIABLES,
    .n_reals = TRACK_IRREGULARITY_N_REALS,
    .n_integers = TRACK_IRREGULARITY_N_INTEGERS,
    .n_booleans = TRACK_IRREGULARITY_N_BOOLEANS,
    .n_strings = TRACK_IRREGULARITY_N_STRINGS,
    .real_start = track_irregularity_real_start,
    .integer_start = track_irregularity_integer_start,
    .boolean_start = track_irregularity_boolean_start,
    .string_start = track_irregularity_string_start,
    .input_reals = track_irregularity_input_reals,
    .n_inputs = TRACK_IRREGULARITY_N_INPUTS,
    .can_interpolate_inputs = TRACK_IRREGULARITY_CAN_INTERPOLATE_INPUTS,
    .state_layout_name = NULL,
    .set_start_values = NULL,
    .build = track_build,
    .release = track_release,
    .release_kept = track_release_kept,
    .calculate_outputs = track_outputs,
    .do_step = track_step,
    .internal_size = track_internal_size,
    .state_layout = NULL,
    .get_internal = track_get_internal,
    .set_internal = track_set_internal,
};
