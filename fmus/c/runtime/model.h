/* The model interface: what one native FMU supplies to the runtime (fmu_runtime.c).

   A model is a `ModelDefinition`: its generated interface (the variables with their value
   references, types, causalities and start values, from the pythonfmu adapter that declares
   the FMU, see fmus/c/codegen/interface.py) and the functions below, written in
   fmus/c/models/<model>.c over the generated model code. The runtime owns the instance and
   every variable's value; a model reads its parameters and inputs from, and writes its outputs
   into, `inst->reals` / `inst->integers` / `inst->strings` at the indices of its generated
   interface header, and keeps everything else it needs in the data it allocates in `build`.
   Nothing of a model lives in a global variable: two instances never share state.

   The calls, in the order the runtime makes them:
   - set_start_values (optional): after the runtime has copied the declared start values, at
     fmi2Instantiate and fmi2Reset;
   - build: at fmi2ExitInitializationMode, or at the first read of an output in initialization
     mode, and again whenever a parameter changed since: read the parameters, refuse a bad one
     (fmu_error naming the parameter, its value and the rule, then return FMU_ERROR), create
     the model data (inst->model_data), write the values in effect back into the variables;
   - calculate_outputs: the outputs at the current communication point from the inputs and the
     internal state (called lazily, before a get, when an input or the state changed);
   - do_step: advance the internal state over [inst->time, inst->time + h] with the current
     inputs, which ramp at `derivatives` [unit/s] where `derivative_set` says so (both NULL
     when the host set no derivative for this step; only for a model that can interpolate its
     inputs);
   - internal_size / get_internal / set_internal: the model's complete internal state as
     doubles, for FMU states (get/set/serialize); `state_layout` names what fixes its layout
     (e.g. the vehicle's number of DOFs), so a state of another layout is refused;
   - release: free the model data (before a new build, at fmi2Reset and fmi2FreeInstance);
   - release_kept (optional): free what the model keeps over builds in inst->model_kept (a cache
     of what its parameters alone fix, e.g. the track's synthesized profile, which a build with
     the same parameters takes again), at fmi2FreeInstance after the last release.
*/
#ifndef RAILCOSIM_MODEL_H
#define RAILCOSIM_MODEL_H

#include <stddef.h>

typedef struct FmuInstance FmuInstance;

typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } FmuStatus;

typedef enum { VAR_REAL = 0, VAR_INTEGER = 1, VAR_BOOLEAN = 2, VAR_STRING = 3 } VariableType;

typedef enum {
    CAUSALITY_PARAMETER = 0, CAUSALITY_CALCULATED_PARAMETER = 1, CAUSALITY_INPUT = 2,
    CAUSALITY_OUTPUT = 3, CAUSALITY_LOCAL = 4, CAUSALITY_INDEPENDENT = 5
} Causality;

typedef enum {
    VARIABILITY_CONSTANT = 0, VARIABILITY_FIXED = 1, VARIABILITY_TUNABLE = 2,
    VARIABILITY_DISCRETE = 3, VARIABILITY_CONTINUOUS = 4
} Variability;

/* One variable of the FMU, as its model description declares it. */
typedef struct {
    const char *name;
    unsigned int value_reference;
    VariableType type;
    Causality causality;
    Variability variability;
    unsigned int index;   /* into the instance's array of this type (reals, integers, ...) */
} VariableInfo;

typedef struct ModelDefinition {
    const char *model_identifier;
    const char *guid;
    const VariableInfo *variables;   /* in value reference order */
    size_t n_variables;
    size_t n_reals, n_integers, n_booleans, n_strings;
    const double *real_start;
    const int *integer_start;
    const int *boolean_start;
    const char *const *string_start;
    const size_t *input_reals;       /* the inputs' indices into the reals, in declaration order */
    size_t n_inputs;
    int can_interpolate_inputs;      /* FMI 2.0 canInterpolateInputs (input derivatives, order 1) */
    const char *state_layout_name;   /* what `state_layout` returns, e.g. "dof"; NULL: no layout */

    void (*set_start_values)(FmuInstance *inst);
    FmuStatus (*build)(FmuInstance *inst);
    void (*release)(FmuInstance *inst);
    void (*release_kept)(FmuInstance *inst);
    FmuStatus (*calculate_outputs)(FmuInstance *inst);
    FmuStatus (*do_step)(FmuInstance *inst, double h, const double *derivatives,
                         const unsigned char *derivative_set);
    size_t (*internal_size)(const FmuInstance *inst);
    int (*state_layout)(const FmuInstance *inst);
    void (*get_internal)(const FmuInstance *inst, double *values);
    void (*set_internal)(FmuInstance *inst, const double *values);
} ModelDefinition;

/* Each model's C file defines the one definition of its FMU. */
extern const ModelDefinition fmu_model_definition;

#endif
