/* The FMI-version-independent core of the native FMUs: one instance of a model, its variables'
   values, the host's logger, the checks of every call's arguments, and FMU state blobs.

   The FMI 2.0 and FMI 3.0 shims (fmi2Functions.c, fmi3Functions.c) check that a call is
   allowed in the instance's state (their standard's table), then call the function of this
   file that does the work. Every failure is logged through the host's logger
   with the category "logStatusError" and a message naming the call, the value and what is
   allowed; the instance then goes to the error state, from which fmi2Reset (fmi3Reset) brings it back.
   All state lives in the instance: there is no global variable.
*/
#ifndef RAILCOSIM_FMU_RUNTIME_H
#define RAILCOSIM_FMU_RUNTIME_H

#include <stdarg.h>
#include <stddef.h>

#include "model.h"

/* The life-cycle states of an instance (FMI 2.0 co-simulation; no step is ever in progress,
   failed or canceled here, since a step returns only when it is done). */
typedef enum {
    FMU_STATE_START_END = 0,
    FMU_STATE_INSTANTIATED,
    FMU_STATE_INITIALIZATION_MODE,
    FMU_STATE_STEP_COMPLETE,
    FMU_STATE_STEP_IN_PROGRESS,
    FMU_STATE_STEP_FAILED,
    FMU_STATE_STEP_CANCELED,
    FMU_STATE_TERMINATED,
    FMU_STATE_ERROR,
    FMU_STATE_FATAL,
    FMU_STATE_COUNT
} FmuLifeState;

#define FMU_STATE_BIT(s) (1u << (unsigned)(s))

/* How the host receives a message: the shim adapts the FMI version's logger to this. */
typedef void (*FmuLogFunction)(const FmuInstance *inst, FmuStatus status, const char *category,
                               const char *message);

/* What differs between the FMI versions in the core's messages and arguments: each shim
   (fmi2Functions.c, fmi3Functions.c) defines one and gives it to fmu_instance_new. */
typedef struct FmuApi {
    const char *state_names[FMU_STATE_COUNT];  /* the version's names of the life-cycle states */
    const char *type_names[4];                 /* by VariableType: "Real" or "Float64", ... */
    const char *instantiate;                   /* "fmi2Instantiate" */
    const char *set_debug_logging;
    const char *reset;
    const char *experiment;                    /* the call that gives the stop time */
    int resource_location_is_uri;              /* FMI 2.0: a file: URI; FMI 3.0: a path */
} FmuApi;

/* The message categories (as the model description's LogCategories declare them). */
#define FMU_LOG_CATEGORY_COUNT 5
extern const char *const fmu_log_categories[FMU_LOG_CATEGORY_COUNT];

struct FmuInstance {
    const ModelDefinition *model;
    const FmuApi *api;
    char *instance_name;
    char *resources_dir;          /* the resources folder as a file system path; NULL if none */

    FmuLogFunction log_function;  /* NULL: the host gave no logger */
    void (*host_logger)(void);    /* the FMI version's logger, for the shim's log_function */
    void *host_environment;       /* the host's componentEnvironment */
    int logging_on;               /* debug messages (fmi2OK status) are logged only when on */
    unsigned int log_categories;  /* bit i: fmu_log_categories[i] enabled */

    FmuLifeState state;
    double time, start_time, stop_time;   /* [s] */
    int stop_time_defined;

    double *reals;
    int *integers;
    int *booleans;
    char **strings;
    unsigned char *explicitly_set;  /* per variable (table order): the host set it before initialization */

    double *input_derivatives;      /* per input (declaration order) [unit/s], for the next step only */
    unsigned char *derivative_set;
    int any_derivative;

    int built;                      /* the model data exist, built from the parameters now set */
    int build_stale;                /* a parameter changed since the build */
    int outputs_dirty;              /* an input or the state changed since the outputs were computed */
    void *model_data;               /* the model's own data (created by its build) */
    void *model_kept;               /* what the model keeps from one build to the next, also over
                                       fmi2Reset (its release_kept frees it at fmi2FreeInstance) */
};

/* ---- messages ----------------------------------------------------------------------------- */

/* Log a message (printf format) with a status and category; debug messages (FMU_OK) only when
   logging is on and their category enabled, warnings and errors always. */
void fmu_log(const FmuInstance *inst, FmuStatus status, const char *category, const char *format, ...);
/* Log an error (category logStatusError). A model's build reports a bad parameter with it. */
void fmu_log_error(const FmuInstance *inst, const char *format, ...);
/* Log an error, put the instance in the error state, return FMU_ERROR. */
FmuStatus fmu_fail(FmuInstance *inst, const char *format, ...);

/* A double as Python's repr writes it (shortest round trip: 0.0, -0.001, 1e-05, nan, inf),
   so messages read the same in both flavours. `buffer` holds at least 32 characters. */
const char *fmu_format_real(double value, char *buffer, size_t size);
#define FMU_REAL_TEXT 32

/* The name of a life-cycle state in the instance's FMI version. */
const char *fmu_state_name(const FmuInstance *inst, FmuLifeState state);

/* 1 if a call allowed in `states` (a set of FMU_STATE_BIT) may be made now; else the reason is
   logged ("<function> is not allowed in state '...' (allowed in: ...)"), the instance goes to
   the error state and 0 is returned. The shims' state tables call it first thing. */
int fmu_call_allowed(FmuInstance *inst, const char *function, unsigned int states);

/* ---- the instance ------------------------------------------------------------------------- */

/* NULL (and a logged reason when possible) on failure. `resource_location` is a file: URI or a
   path, as `api` says. */
FmuInstance *fmu_instance_new(const ModelDefinition *model, const FmuApi *api, const char *instance_name,
                              const char *resource_location, FmuLogFunction log_function,
                              void (*host_logger)(void), void *host_environment, int logging_on);
void fmu_instance_free(FmuInstance *inst);
void fmu_set_debug_logging(FmuInstance *inst, int logging_on, size_t n_categories, const char *const categories[]);

/* ---- the calls (the shim has checked the state already) ----------------------------------- */

FmuStatus fmu_reset(FmuInstance *inst);
FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *function, double start_time,
                               int stop_time_defined, double stop_time);
FmuStatus fmu_enter_initialization(FmuInstance *inst);
FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *function);
FmuStatus fmu_terminate(FmuInstance *inst);
FmuStatus fmu_do_step(FmuInstance *inst, const char *function, double current_time, double step_size);

FmuStatus fmu_get_reals(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, double values[]);
FmuStatus fmu_set_reals(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const double values[]);
FmuStatus fmu_get_integers(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, int values[]);
FmuStatus fmu_set_integers(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const int values[]);
FmuStatus fmu_get_booleans(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, int values[]);
FmuStatus fmu_set_booleans(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const int values[]);
FmuStatus fmu_get_strings(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const char *values[]);
FmuStatus fmu_set_strings(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const char *const values[]);
FmuStatus fmu_set_input_derivatives(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                                    const int orders[], const double values[]);

/* ---- FMU states --------------------------------------------------------------------------- */

typedef struct FmuSavedState FmuSavedState;

/* Save into `*saved` (a new one when *saved is NULL, else overwritten in place). */
FmuStatus fmu_state_get(FmuInstance *inst, const char *function, FmuSavedState **saved);
FmuStatus fmu_state_set(FmuInstance *inst, const char *function, const FmuSavedState *saved);
void fmu_state_free(FmuSavedState *saved);
/* Free *saved (if any) and set *saved to NULL; `saved` may be NULL. */
void fmu_state_release(FmuSavedState **saved);
size_t fmu_state_serialized_size(const FmuSavedState *saved);
/* *size = the serialized size of `saved`, or a refusal when either is NULL. */
FmuStatus fmu_state_size(FmuInstance *inst, const char *function, const FmuSavedState *saved, size_t *size);
FmuStatus fmu_state_serialize(FmuInstance *inst, const char *function, const FmuSavedState *saved,
                              unsigned char *bytes, size_t size);
/* Checks the blob completely (magic, format, FMU, version, layout, sizes, time, values) and
   refuses anything else with the reason. */
FmuStatus fmu_state_deserialize(FmuInstance *inst, const char *function, const unsigned char *bytes,
                                size_t size, FmuSavedState **saved);

/* ---- for models --------------------------------------------------------------------------- */

/* The variable of a value reference, NULL if the FMU has none. */
const VariableInfo *fmu_variable(const FmuInstance *inst, unsigned int value_reference);
/* 1 if the host set the variable of `type` at `index` of the instance's array of that type
   (reals, integers, ...) before initialization: a value set explicitly overrides a preset. */
int fmu_explicitly_set(const FmuInstance *inst, VariableType type, size_t index);

#endif
