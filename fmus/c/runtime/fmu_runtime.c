/* The FMI-version-independent core of the native FMUs (see fmu_runtime.h). */
#include "fmu_runtime.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const fmu_log_categories[FMU_LOG_CATEGORY_COUNT] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll",
};

const char *fmu_state_name(const FmuInstance *inst, FmuLifeState state)
{
    return (unsigned)state < FMU_STATE_COUNT ? inst->api->state_names[state] : "unknown";
}

int fmu_call_allowed(FmuInstance *inst, const char *function, unsigned int states)
{
    if (inst == NULL)
        return 0;
    if (states & FMU_STATE_BIT(inst->state))
        return 1;
    char names[256];
    size_t k = 0;
    names[0] = '\0';
    for (int s = 0; s < FMU_STATE_COUNT; s++)
        if (states & FMU_STATE_BIT(s))
            k += (size_t)snprintf(names + k, sizeof names - k, "%s%s", k ? ", " : "", fmu_state_name(inst, (FmuLifeState)s));
    fmu_fail(inst, "%s is not allowed in state '%s' (allowed in: %s)", function, fmu_state_name(inst, inst->state),
             names);
    return 0;
}

/* ---- messages ------------------------------------------------------------------------------ */

#define MESSAGE_SIZE 2048

static int category_enabled(const FmuInstance *inst, const char *category)
{
    for (unsigned i = 0; i < FMU_LOG_CATEGORY_COUNT; i++)
        if (strcmp(category, fmu_log_categories[i]) == 0)
            return (inst->log_categories >> i) & 1u;
    return 1;
}

static void log_va(const FmuInstance *inst, FmuStatus status, const char *category, const char *format, va_list args)
{
    if (inst == NULL || inst->log_function == NULL)
        return;
    if (status == FMU_OK && !(inst->logging_on && category_enabled(inst, category)))
        return;
    char message[MESSAGE_SIZE];
    vsnprintf(message, sizeof message, format, args);
    inst->log_function(inst, status, category, message);
}

void fmu_log(const FmuInstance *inst, FmuStatus status, const char *category, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    log_va(inst, status, category, format, args);
    va_end(args);
}

void fmu_log_error(const FmuInstance *inst, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    log_va(inst, FMU_ERROR, "logStatusError", format, args);
    va_end(args);
}

FmuStatus fmu_fail(FmuInstance *inst, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    log_va(inst, FMU_ERROR, "logStatusError", format, args);
    va_end(args);
    inst->state = FMU_STATE_ERROR;
    return FMU_ERROR;
}

/* Python's repr of a float: the shortest digits that read back as the same double, in fixed
   notation when the decimal exponent is in [-4, 16), else scientific with two exponent digits. */
const char *fmu_format_real(double value, char *buffer, size_t size)
{
    if (isnan(value)) {
        snprintf(buffer, size, "nan");
        return buffer;
    }
    if (isinf(value)) {
        snprintf(buffer, size, value > 0 ? "inf" : "-inf");
        return buffer;
    }
    char scientific[40];
    int precision;
    for (precision = 1; precision <= 17; precision++) {
        snprintf(scientific, sizeof scientific, "%.*e", precision - 1, value);
        if (strtod(scientific, NULL) == value)
            break;
    }
    /* scientific: [-]d[.ddd]e[+-]x */
    const char *p = scientific;
    int negative = (*p == '-');
    if (negative)
        p++;
    char digits[24];
    int n_digits = 0;
    for (; *p != 'e' && *p != '\0'; p++)
        if (*p >= '0' && *p <= '9' && n_digits < 23)
            digits[n_digits++] = *p;
    digits[n_digits] = '\0';
    int exponent = (*p == 'e') ? atoi(p + 1) : 0;
    while (n_digits > 1 && digits[n_digits - 1] == '0')   /* %.*e pads; repr does not */
        digits[--n_digits] = '\0';
    int decimal_point = exponent + 1;   /* digits d1 d2 ... = 0.d1d2... * 10^decimal_point */
    char out[64];
    size_t k = 0;
    if (negative)
        out[k++] = '-';
    if (decimal_point > -4 && decimal_point <= 16) {
        if (decimal_point <= 0) {
            out[k++] = '0';
            out[k++] = '.';
            for (int i = 0; i < -decimal_point; i++)
                out[k++] = '0';
            for (int i = 0; i < n_digits; i++)
                out[k++] = digits[i];
        } else {
            for (int i = 0; i < decimal_point; i++)
                out[k++] = i < n_digits ? digits[i] : '0';
            out[k++] = '.';
            if (n_digits > decimal_point)
                for (int i = decimal_point; i < n_digits; i++)
                    out[k++] = digits[i];
            else
                out[k++] = '0';
        }
        out[k] = '\0';
    } else {
        out[k++] = digits[0];
        if (n_digits > 1) {
            out[k++] = '.';
            for (int i = 1; i < n_digits; i++)
                out[k++] = digits[i];
        }
        snprintf(out + k, sizeof out - k, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
    }
    snprintf(buffer, size, "%s", out);
    return buffer;
}

/* ---- the instance -------------------------------------------------------------------------- */

static char *copy_text(const char *text)
{
    if (text == NULL)
        return NULL;
    size_t n = strlen(text) + 1;
    char *copy = malloc(n);
    if (copy != NULL)
        memcpy(copy, text, n);
    return copy;
}

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The file system path of a file: URI (file:///p, file:/p, file://localhost/p), percent
   escapes decoded, without a trailing slash; NULL for anything else. */
static char *path_of_uri(const char *uri)
{
    if (uri == NULL || strncmp(uri, "file:", 5) != 0)
        return NULL;
    const char *p = uri + 5;
    if (strncmp(p, "///", 3) == 0)
        p += 2;
    else if (strncmp(p, "//localhost/", 12) == 0)
        p += 11;
    else if (strncmp(p, "//", 2) == 0)
        return NULL;   /* another host */
#ifdef _WIN32
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':')
        p++;   /* file:///C:/... */
#endif
    char *path = malloc(strlen(p) + 1);
    if (path == NULL)
        return NULL;
    size_t k = 0;
    for (; *p; p++) {
        int hi, lo;
        if (*p == '%' && (hi = hex_value(p[1])) >= 0 && (lo = hex_value(p[2])) >= 0) {
            path[k++] = (char)(hi * 16 + lo);
            p += 2;
        } else {
            path[k++] = *p;
        }
    }
    while (k > 1 && path[k - 1] == '/')
        k--;
    path[k] = '\0';
    return path;
}

/* FMI 3.0 gives the resources folder as a path (with a trailing separator); NULL if none. */
static char *path_of(const char *path)
{
    if (path == NULL || path[0] == '\0')
        return NULL;
    char *copy = copy_text(path);
    size_t k = copy != NULL ? strlen(copy) : 0;
    while (k > 1 && (copy[k - 1] == '/' || copy[k - 1] == '\\'))
        copy[--k] = '\0';
    return copy;
}

static void free_strings(FmuInstance *inst)
{
    if (inst->strings == NULL)
        return;
    for (size_t i = 0; i < inst->model->n_strings; i++) {
        free(inst->strings[i]);
        inst->strings[i] = NULL;
    }
}

static void release_model(FmuInstance *inst)
{
    if ((inst->built || inst->model_data != NULL) && inst->model->release != NULL)
        inst->model->release(inst);   /* also what a failed build left */
    inst->model_data = NULL;
    inst->built = 0;
}

/* The Real, Integer and Boolean values of a model, copied from one set of arrays to another. */
static void copy_values(const ModelDefinition *m, double *reals, int *integers, int *booleans,
                        const double *from_reals, const int *from_integers, const int *from_booleans)
{
    if (m->n_reals)
        memcpy(reals, from_reals, m->n_reals * sizeof(double));
    if (m->n_integers)
        memcpy(integers, from_integers, m->n_integers * sizeof(int));
    if (m->n_booleans)
        memcpy(booleans, from_booleans, m->n_booleans * sizeof(int));
}

/* The start values, the experiment and the life cycle of a new instance. */
static int set_start(FmuInstance *inst)
{
    const ModelDefinition *m = inst->model;
    release_model(inst);
    copy_values(m, inst->reals, inst->integers, inst->booleans, m->real_start, m->integer_start, m->boolean_start);
    free_strings(inst);
    for (size_t i = 0; i < m->n_strings; i++)
        if ((inst->strings[i] = copy_text(m->string_start[i])) == NULL)
            return 0;
    memset(inst->explicitly_set, 0, m->n_variables);
    for (size_t i = 0; i < m->n_inputs; i++) {
        inst->input_derivatives[i] = 0.0;
        inst->derivative_set[i] = 0;
    }
    inst->any_derivative = 0;
    inst->state = FMU_STATE_INSTANTIATED;
    inst->time = inst->start_time = 0.0;
    inst->stop_time = 0.0;
    inst->stop_time_defined = 0;
    inst->build_stale = 1;
    inst->outputs_dirty = 1;
    if (m->set_start_values != NULL)
        m->set_start_values(inst);
    return 1;
}

static void *zeroed(size_t n, size_t size)
{
    return calloc(n > 0 ? n : 1, size);
}

FmuInstance *fmu_instance_new(const ModelDefinition *model, const FmuApi *api, const char *instance_name,
                              const char *resource_location, FmuLogFunction log_function,
                              void (*host_logger)(void), void *host_environment, int logging_on)
{
    FmuInstance *inst = calloc(1, sizeof *inst);
    if (inst == NULL)
        return NULL;
    inst->model = model;
    inst->api = api;
    inst->log_function = log_function;
    inst->host_logger = host_logger;
    inst->host_environment = host_environment;
    inst->logging_on = logging_on;
    inst->log_categories = (1u << FMU_LOG_CATEGORY_COUNT) - 1u;
    inst->instance_name = copy_text(instance_name != NULL ? instance_name : "");
    inst->resources_dir = api->resource_location_is_uri ? path_of_uri(resource_location) : path_of(resource_location);
    inst->reals = zeroed(model->n_reals, sizeof(double));
    inst->integers = zeroed(model->n_integers, sizeof(int));
    inst->booleans = zeroed(model->n_booleans, sizeof(int));
    inst->strings = zeroed(model->n_strings, sizeof(char *));
    inst->explicitly_set = zeroed(model->n_variables, 1);
    inst->input_derivatives = zeroed(model->n_inputs, sizeof(double));
    inst->derivative_set = zeroed(model->n_inputs, 1);
    if (inst->instance_name == NULL || inst->reals == NULL || inst->integers == NULL || inst->booleans == NULL
        || inst->strings == NULL || inst->explicitly_set == NULL || inst->input_derivatives == NULL
        || inst->derivative_set == NULL || !set_start(inst)) {
        fmu_log_error(inst, "%s: out of memory", api->instantiate);
        fmu_instance_free(inst);
        return NULL;
    }
    return inst;
}

void fmu_instance_free(FmuInstance *inst)
{
    if (inst == NULL)
        return;
    release_model(inst);
    if (inst->model_kept != NULL && inst->model->release_kept != NULL)
        inst->model->release_kept(inst);
    inst->model_kept = NULL;
    free_strings(inst);
    free(inst->strings);
    free(inst->reals);
    free(inst->integers);
    free(inst->booleans);
    free(inst->explicitly_set);
    free(inst->input_derivatives);
    free(inst->derivative_set);
    free(inst->resources_dir);
    free(inst->instance_name);
    free(inst);
}

void fmu_set_debug_logging(FmuInstance *inst, int logging_on, size_t n_categories, const char *const categories[])
{
    inst->logging_on = logging_on;
    if (n_categories == 0 || categories == NULL) {
        inst->log_categories = (1u << FMU_LOG_CATEGORY_COUNT) - 1u;
        return;
    }
    inst->log_categories = 0;
    for (size_t k = 0; k < n_categories; k++) {
        int known = 0;
        for (unsigned i = 0; i < FMU_LOG_CATEGORY_COUNT; i++)
            if (categories[k] != NULL && strcmp(categories[k], fmu_log_categories[i]) == 0) {
                inst->log_categories |= 1u << i;
                known = 1;
            }
        if (!known)
            fmu_log(inst, FMU_WARNING, "logStatusWarning",
                    "%s: log category '%s' is not one of this FMU's", inst->api->set_debug_logging,
                    categories[k] ? categories[k] : "(null)");
    }
}

/* ---- variables ----------------------------------------------------------------------------- */

const VariableInfo *fmu_variable(const FmuInstance *inst, unsigned int vr)
{
    const ModelDefinition *m = inst->model;
    if (vr < m->n_variables && m->variables[vr].value_reference == vr)
        return &m->variables[vr];
    size_t lo = 0, hi = m->n_variables;   /* the table is in value reference order */
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (m->variables[mid].value_reference < vr)
            lo = mid + 1;
        else
            hi = mid;
    }
    return (lo < m->n_variables && m->variables[lo].value_reference == vr) ? &m->variables[lo] : NULL;
}

int fmu_explicitly_set(const FmuInstance *inst, VariableType type, size_t index)
{
    const ModelDefinition *m = inst->model;
    for (size_t i = 0; i < m->n_variables; i++)
        if (m->variables[i].type == type && m->variables[i].index == index)
            return inst->explicitly_set[i];
    return 0;
}

static size_t position_of(const FmuInstance *inst, const VariableInfo *v)
{
    return (size_t)(v - inst->model->variables);
}


/* Build the model when it is not built from the parameters now set. */
static FmuStatus ensure_built(FmuInstance *inst)
{
    if (inst->built && !inst->build_stale)
        return FMU_OK;
    release_model(inst);
    if (inst->model->build(inst) > FMU_WARNING) {
        release_model(inst);
        inst->state = FMU_STATE_ERROR;
        return FMU_ERROR;
    }
    inst->built = 1;
    inst->build_stale = 0;
    inst->outputs_dirty = 1;
    return FMU_OK;
}

/* The outputs from the current inputs and state, when something changed since. */
static FmuStatus refresh_outputs(FmuInstance *inst)
{
    if (!inst->outputs_dirty)
        return FMU_OK;
    if (inst->state == FMU_STATE_INITIALIZATION_MODE) {
        /* outputs are available in initialization mode, computed from the values set so far;
           the build sees the parameters (and refuses bad ones) here already */
        if (ensure_built(inst) > FMU_WARNING)
            return FMU_ERROR;
    } else if (!inst->built || inst->build_stale) {
        return FMU_OK;   /* before a successful build: the values as they are */
    }
    if (inst->model->calculate_outputs(inst) > FMU_WARNING) {
        inst->state = FMU_STATE_ERROR;
        return FMU_ERROR;
    }
    inst->outputs_dirty = 0;
    return FMU_OK;
}

/* "[9999, 10000]": the value references that are not of `type`, for the message. */
static FmuStatus refuse_references(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                                   VariableType type)
{
    char list[512];
    size_t k = 0, shown = 0;
    list[k++] = '[';
    for (size_t i = 0; i < n && k < sizeof list - 40; i++) {
        const VariableInfo *v = fmu_variable(inst, vr[i]);
        if (v == NULL || v->type != type)
            k += (size_t)snprintf(list + k, sizeof list - k, "%s%u", shown++ ? ", " : "", vr[i]);
    }
    snprintf(list + k, sizeof list - k, "]");
    return fmu_fail(inst, "%s: value reference(s) %s are not %s variables of %s", function, list,
                    inst->api->type_names[type], inst->model->model_identifier);
}

/* The variables of vr[] (all of `type`), or a refusal. */
static FmuStatus lookup(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                        VariableType type, const VariableInfo **found)
{
    if (n > 0 && vr == NULL)
        return fmu_fail(inst, "%s: the value references are NULL", function);
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = fmu_variable(inst, vr[i]);
        if (v == NULL || v->type != type) {
            if (type == VAR_REAL)
                return refuse_references(inst, function, vr, n, type);
            return fmu_fail(inst, "%s: value reference %u is not %s %s variable of %s", function, vr[i],
                            type == VAR_INTEGER ? "an" : "a", inst->api->type_names[type], inst->model->model_identifier);
        }
        if (found != NULL)
            found[i] = v;
    }
    return FMU_OK;
}

FmuStatus fmu_get_reals(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, double values[])
{
    if (lookup(inst, function, vr, n, VAR_REAL, NULL) > FMU_WARNING)
        return FMU_ERROR;
    if (n > 0 && values == NULL)
        return fmu_fail(inst, "%s: the value array is NULL", function);
    if (refresh_outputs(inst) > FMU_WARNING)
        return FMU_ERROR;
    const ModelDefinition *m = inst->model;
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = (vr[i] < m->n_variables && m->variables[vr[i]].value_reference == vr[i])
                                ? &m->variables[vr[i]] : fmu_variable(inst, vr[i]);
        values[i] = inst->reals[v->index];
    }
    return FMU_OK;
}

/* Can the host set this variable now? Inputs always (FMI: in instantiated, initialization mode
   and step complete), parameters of variability fixed before the exit of initialization mode only. */
static int settable(const FmuInstance *inst, const VariableInfo *v)
{
    if (v->causality == CAUSALITY_INPUT)
        return 1;
    if (v->causality != CAUSALITY_PARAMETER)
        return 0;
    return inst->state != FMU_STATE_STEP_COMPLETE || v->variability == VARIABILITY_TUNABLE;
}

static FmuStatus refuse_set(FmuInstance *inst, const char *function, const VariableInfo **found, size_t n)
{
    char names[1024];
    size_t k = 0, shown = 0;
    names[k++] = '[';
    for (size_t i = 0; i < n && k < sizeof names - 80; i++)
        if (!settable(inst, found[i]))
            k += (size_t)snprintf(names + k, sizeof names - k, "%s'%s'", shown++ ? ", " : "", found[i]->name);
    snprintf(names + k, sizeof names - k, "]");
    return fmu_fail(inst, "%s: variable(s) %s cannot be set %s", function, names,
                    inst->state == FMU_STATE_STEP_COMPLETE ? "after initialization (only inputs can)"
                                                           : "(outputs are computed)");
}

/* After a host's set: what must be computed again. */
static void after_set(FmuInstance *inst, const VariableInfo *v)
{
    if (inst->state != FMU_STATE_STEP_COMPLETE)
        inst->explicitly_set[position_of(inst, v)] = 1;
    if (v->causality == CAUSALITY_PARAMETER)
        inst->build_stale = 1;
    inst->outputs_dirty = 1;
}

#define MAX_STACK_LOOKUP 64

FmuStatus fmu_set_reals(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const double values[])
{
    const VariableInfo *stack[MAX_STACK_LOOKUP];
    const VariableInfo **found = n <= MAX_STACK_LOOKUP ? stack : malloc(n * sizeof *found);
    FmuStatus status = FMU_OK;
    if (found == NULL)
        return fmu_fail(inst, "%s: out of memory", function);
    if (lookup(inst, function, vr, n, VAR_REAL, found) > FMU_WARNING) {
        status = FMU_ERROR;
        goto done;
    }
    if (n > 0 && values == NULL) {
        status = fmu_fail(inst, "%s: the value array is NULL", function);
        goto done;
    }
    for (size_t i = 0; i < n; i++)
        if (!settable(inst, found[i])) {
            status = refuse_set(inst, function, found, n);
            goto done;
        }
    for (size_t i = 0; i < n; i++)
        if (found[i]->causality == CAUSALITY_INPUT && !isfinite(values[i])) {
            char value[FMU_REAL_TEXT], time[FMU_REAL_TEXT];
            status = fmu_fail(inst, "%s: input %s = %s at t = %s s is not allowed: inputs must be finite", function,
                              found[i]->name, fmu_format_real(values[i], value, sizeof value),
                              fmu_format_real(inst->time, time, sizeof time));
            goto done;
        }
    for (size_t i = 0; i < n; i++) {
        inst->reals[found[i]->index] = values[i];
        after_set(inst, found[i]);
    }
done:
    if (found != stack)
        free(found);
    return status;
}

static FmuStatus get_ints(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, int values[],
                          VariableType type, const int *array)
{
    const VariableInfo *v;
    if (n > 0 && values == NULL)
        return fmu_fail(inst, "%s: the value array is NULL", function);
    for (size_t i = 0; i < n; i++) {
        if (lookup(inst, function, &vr[i], 1, type, &v) > FMU_WARNING)
            return FMU_ERROR;
        values[i] = array[v->index];
    }
    return FMU_OK;
}

/* Every vr[] a variable of `type` the host may set now (values given), or the refusal. */
static FmuStatus check_settable(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                                VariableType type, const void *values)
{
    const VariableInfo *v;
    if (n > 0 && values == NULL)
        return fmu_fail(inst, "%s: the value array is NULL", function);
    for (size_t i = 0; i < n; i++) {
        if (lookup(inst, function, &vr[i], 1, type, &v) > FMU_WARNING)
            return FMU_ERROR;
        if (!settable(inst, v))
            return refuse_set(inst, function, &v, 1);   /* the rule and words of every type */
    }
    return FMU_OK;
}

static FmuStatus set_ints(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                          const int values[], VariableType type, int *array)
{
    const VariableInfo *v;
    if (check_settable(inst, function, vr, n, type, values) > FMU_WARNING)
        return FMU_ERROR;
    for (size_t i = 0; i < n; i++) {
        lookup(inst, function, &vr[i], 1, type, &v);
        array[v->index] = (type == VAR_BOOLEAN) ? (values[i] != 0) : values[i];
        after_set(inst, v);
    }
    return FMU_OK;
}

FmuStatus fmu_get_integers(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, int values[])
{
    return get_ints(inst, function, vr, n, values, VAR_INTEGER, inst->integers);
}

FmuStatus fmu_set_integers(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const int values[])
{
    return set_ints(inst, function, vr, n, values, VAR_INTEGER, inst->integers);
}

FmuStatus fmu_get_booleans(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, int values[])
{
    return get_ints(inst, function, vr, n, values, VAR_BOOLEAN, inst->booleans);
}

FmuStatus fmu_set_booleans(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const int values[])
{
    return set_ints(inst, function, vr, n, values, VAR_BOOLEAN, inst->booleans);
}

FmuStatus fmu_get_strings(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n, const char *values[])
{
    const VariableInfo *v;
    if (n > 0 && values == NULL)
        return fmu_fail(inst, "%s: the value array is NULL", function);
    for (size_t i = 0; i < n; i++) {
        if (lookup(inst, function, &vr[i], 1, VAR_STRING, &v) > FMU_WARNING)
            return FMU_ERROR;
        values[i] = inst->strings[v->index];   /* valid until the next set, reset or free */
    }
    return FMU_OK;
}

FmuStatus fmu_set_strings(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                          const char *const values[])
{
    const VariableInfo *v;
    if (check_settable(inst, function, vr, n, VAR_STRING, values) > FMU_WARNING)
        return FMU_ERROR;
    for (size_t i = 0; i < n; i++)
        if (values[i] == NULL) {
            lookup(inst, function, &vr[i], 1, VAR_STRING, &v);
            return fmu_fail(inst, "%s: the value of %s is NULL, not a string", function, v->name);
        }
    for (size_t i = 0; i < n; i++) {
        lookup(inst, function, &vr[i], 1, VAR_STRING, &v);
        char *copy = copy_text(values[i]);
        if (copy == NULL)
            return fmu_fail(inst, "%s: out of memory", function);
        free(inst->strings[v->index]);
        inst->strings[v->index] = copy;
        after_set(inst, v);
    }
    return FMU_OK;
}

FmuStatus fmu_set_input_derivatives(FmuInstance *inst, const char *function, const unsigned int vr[], size_t n,
                                    const int orders[], const double values[])
{
    const ModelDefinition *m = inst->model;
    if (!m->can_interpolate_inputs)
        return fmu_fail(inst, "%s is not supported: this FMU does not interpolate its inputs "
                        "(canInterpolateInputs = false)", function);
    if (n > 0 && (orders == NULL || values == NULL))
        return fmu_fail(inst, "%s: the order or value array is NULL", function);
    if (lookup(inst, function, vr, n, VAR_REAL, NULL) > FMU_WARNING)
        return FMU_ERROR;
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = fmu_variable(inst, vr[i]);
        if (v->causality != CAUSALITY_INPUT)
            return fmu_fail(inst, "%s: derivative of %s is not allowed: %s is not an input", function, v->name, v->name);
        if (orders[i] != 1)
            return fmu_fail(inst, "%s: derivative order = %d of %s is not allowed: must be 1 (this FMU ramps its "
                            "inputs linearly over a step)", function, orders[i], v->name);
        if (!isfinite(values[i])) {
            char value[FMU_REAL_TEXT];
            return fmu_fail(inst, "%s: derivative of %s = %s is not allowed: must be finite", function, v->name,
                            fmu_format_real(values[i], value, sizeof value));
        }
    }
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = fmu_variable(inst, vr[i]);
        for (size_t k = 0; k < m->n_inputs; k++)
            if (m->input_reals[k] == v->index) {
                inst->input_derivatives[k] = values[i];
                inst->derivative_set[k] = 1;
                inst->any_derivative = 1;
            }
    }
    return FMU_OK;
}

/* ---- the life cycle ------------------------------------------------------------------------ */

FmuStatus fmu_reset(FmuInstance *inst)
{
    if (!set_start(inst))
        return fmu_fail(inst, "%s: out of memory", inst->api->reset);
    return FMU_OK;
}

FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *function, double start_time, int stop_time_defined,
                               double stop_time)
{
    char a[FMU_REAL_TEXT], b[FMU_REAL_TEXT];
    if (!isfinite(start_time))
        return fmu_fail(inst, "%s: startTime = %s s is not allowed: must be finite", function,
                        fmu_format_real(start_time, a, sizeof a));
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return fmu_fail(inst, "%s: stopTime = %s s is not allowed: must be finite and >= startTime = %s s", function,
                        fmu_format_real(stop_time, a, sizeof a), fmu_format_real(start_time, b, sizeof b));
    inst->start_time = inst->time = start_time;
    inst->stop_time_defined = stop_time_defined != 0;
    inst->stop_time = stop_time_defined ? stop_time : 0.0;
    return FMU_OK;
}

FmuStatus fmu_enter_initialization(FmuInstance *inst)
{
    inst->state = FMU_STATE_INITIALIZATION_MODE;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(FmuInstance *inst, const char *function)
{
    (void)function;
    if (ensure_built(inst) > FMU_WARNING)
        return FMU_ERROR;
    inst->state = FMU_STATE_STEP_COMPLETE;
    inst->outputs_dirty = 1;
    return FMU_OK;
}

FmuStatus fmu_terminate(FmuInstance *inst)
{
    inst->state = FMU_STATE_TERMINATED;
    return FMU_OK;
}

static double ulp(double x)
{
    x = fabs(x);
    return isfinite(x) ? nextafter(x, INFINITY) - x : x;
}

FmuStatus fmu_do_step(FmuInstance *inst, const char *function, double t, double h)
{
    char a[FMU_REAL_TEXT], b[FMU_REAL_TEXT], c[FMU_REAL_TEXT];
    if (!(h > 0.0 && isfinite(h)))
        return fmu_fail(inst, "%s: communicationStepSize = %s s is not allowed: must be finite and > 0", function,
                        fmu_format_real(h, a, sizeof a));
    /* The host's time and ours may differ by rounding (k*h against a running sum), not more. */
    if (!(fabs(t - inst->time) <= 1e-6 * h + 8.0 * ulp(inst->time)))
        return fmu_fail(inst, "%s: currentCommunicationPoint = %s s is not allowed: the FMU is at t = %s s, and a "
                        "step starts where the last one ended", function, fmu_format_real(t, a, sizeof a),
                        fmu_format_real(inst->time, b, sizeof b));
    if (inst->stop_time_defined && !(t + h <= inst->stop_time + 1e-6 * h + 8.0 * ulp(inst->stop_time)))
        return fmu_fail(inst, "%s: a step of %s s from t = %s s ends past stopTime = %s s, the end of the experiment "
                        "given to %s", function, fmu_format_real(h, a, sizeof a),
                        fmu_format_real(t, b, sizeof b), fmu_format_real(inst->stop_time, c, sizeof c),
                        inst->api->experiment);
    FmuStatus status = inst->model->do_step(inst, h, inst->any_derivative ? inst->input_derivatives : NULL,
                                            inst->any_derivative ? inst->derivative_set : NULL);
    if (status > FMU_WARNING) {
        inst->state = FMU_STATE_ERROR;
        return FMU_ERROR;
    }
    inst->time = t + h;
    for (size_t i = 0; i < inst->model->n_inputs; i++)   /* they held for this step only */
        inst->derivative_set[i] = 0;
    inst->any_derivative = 0;
    inst->outputs_dirty = 1;
    return status;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

struct FmuSavedState {
    const ModelDefinition *model;
    FmuLifeState state;
    double time;
    int layout;
    int built;
    size_t n_internal;
    double *reals;
    int *integers;
    int *booleans;
    char **strings;
    unsigned char *explicitly_set;
    double *input_derivatives;
    unsigned char *derivative_set;
    double *internal;
};

/* The serialized state: a fixed header, then little-endian doubles, then the strings. */
static const unsigned char STATE_MAGIC[4] = {'R', 'C', 'N', 'S'};
static const unsigned char PYTHONFMU_STATE_MAGIC[4] = {'R', 'C', 'F', 'S'};
#define STATE_FORMAT 1u
#define GUID_FIELD 48
#define IDENTIFIER_FIELD 64
enum {
    OFFSET_MAGIC = 0, OFFSET_FORMAT = 4, OFFSET_GUID = 8, OFFSET_IDENTIFIER = OFFSET_GUID + GUID_FIELD,
    OFFSET_STATE = OFFSET_IDENTIFIER + IDENTIFIER_FIELD, OFFSET_LAYOUT = OFFSET_STATE + 4,
    OFFSET_BUILT = OFFSET_LAYOUT + 4, OFFSET_COUNTS = OFFSET_BUILT + 4,   /* 8 counts of 4 bytes */
    OFFSET_TIME = OFFSET_COUNTS + 8 * 4 + 4, HEADER_SIZE = OFFSET_TIME + 8
};
enum { COUNT_REALS, COUNT_INTEGERS, COUNT_BOOLEANS, COUNT_STRINGS, COUNT_STRING_BYTES, COUNT_VARIABLES,
       COUNT_INPUTS, COUNT_INTERNAL };

/* Little-endian fields, whatever the byte order of the machine. */
static void put_le(unsigned char *p, uint64_t v, int bytes)
{
    for (int i = 0; i < bytes; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_le(const unsigned char *p, int bytes)
{
    uint64_t v = 0;
    for (int i = 0; i < bytes; i++)
        v |= (uint64_t)p[i] << (8 * i);
    return v;
}

static void put_u32(unsigned char *p, uint32_t v)
{
    put_le(p, v, 4);
}

static uint32_t get_u32(const unsigned char *p)
{
    return (uint32_t)get_le(p, 4);
}

static void put_f64(unsigned char *p, double x)
{
    uint64_t bits;
    memcpy(&bits, &x, 8);
    put_le(p, bits, 8);
}

static double get_f64(const unsigned char *p)
{
    uint64_t bits = get_le(p, 8);
    double x;
    memcpy(&x, &bits, 8);
    return x;
}

/* Free what a saved state holds, keeping the struct (and its model). */
static void saved_clear(FmuSavedState *s)
{
    if (s->strings != NULL)
        for (size_t i = 0; i < s->model->n_strings; i++)
            free(s->strings[i]);
    free(s->strings);
    free(s->reals);
    free(s->integers);
    free(s->booleans);
    free(s->explicitly_set);
    free(s->input_derivatives);
    free(s->derivative_set);
    free(s->internal);
    const ModelDefinition *model = s->model;
    memset(s, 0, sizeof *s);
    s->model = model;
}

void fmu_state_free(FmuSavedState *saved)
{
    if (saved == NULL)
        return;
    saved_clear(saved);
    free(saved);
}

void fmu_state_release(FmuSavedState **saved)
{
    if (saved == NULL)
        return;
    fmu_state_free(*saved);
    *saved = NULL;
}

static int saved_alloc(FmuSavedState *s, size_t n_internal)
{
    const ModelDefinition *m = s->model;
    s->reals = zeroed(m->n_reals, sizeof(double));
    s->integers = zeroed(m->n_integers, sizeof(int));
    s->booleans = zeroed(m->n_booleans, sizeof(int));
    s->strings = zeroed(m->n_strings, sizeof(char *));
    s->explicitly_set = zeroed(m->n_variables, 1);
    s->input_derivatives = zeroed(m->n_inputs, sizeof(double));
    s->derivative_set = zeroed(m->n_inputs, 1);
    s->internal = zeroed(n_internal, sizeof(double));
    s->n_internal = n_internal;
    return s->reals && s->integers && s->booleans && s->strings && s->explicitly_set && s->input_derivatives
           && s->derivative_set && s->internal;
}

static FmuSavedState *saved_new(const ModelDefinition *m, size_t n_internal)
{
    FmuSavedState *s = calloc(1, sizeof *s);
    if (s == NULL)
        return NULL;
    s->model = m;
    if (!saved_alloc(s, n_internal)) {
        fmu_state_free(s);
        return NULL;
    }
    return s;
}

FmuStatus fmu_state_get(FmuInstance *inst, const char *function, FmuSavedState **saved)
{
    const ModelDefinition *m = inst->model;
    if (saved == NULL)
        return fmu_fail(inst, "%s: FMUstate is NULL", function);
    if (*saved != NULL && (*saved)->model != m)
        return fmu_fail(inst, "%s: the FMUstate to overwrite is not a state of %s", function, m->model_identifier);
    int built = inst->built && !inst->build_stale;
    size_t n_internal = built ? m->internal_size(inst) : 0;
    FmuSavedState *s = saved_new(m, n_internal);
    if (s == NULL)
        return fmu_fail(inst, "%s: out of memory", function);
    s->state = inst->state;
    s->time = inst->time;
    s->built = built;
    s->layout = (built && m->state_layout != NULL) ? m->state_layout(inst) : 0;
    copy_values(m, s->reals, s->integers, s->booleans, inst->reals, inst->integers, inst->booleans);
    for (size_t i = 0; i < m->n_strings; i++)
        if ((s->strings[i] = copy_text(inst->strings[i])) == NULL) {
            fmu_state_free(s);
            return fmu_fail(inst, "%s: out of memory", function);
        }
    memcpy(s->explicitly_set, inst->explicitly_set, m->n_variables);
    for (size_t i = 0; i < m->n_inputs; i++) {
        s->input_derivatives[i] = inst->input_derivatives[i];
        s->derivative_set[i] = inst->derivative_set[i];
    }
    if (built && n_internal > 0)
        m->get_internal(inst, s->internal);
    if (*saved != NULL) {   /* overwrite in place: the host keeps its pointer */
        saved_clear(*saved);
        **saved = *s;
        free(s);
    } else {
        *saved = s;
    }
    return FMU_OK;
}

/* Refuse a state that this instance, as it is now, cannot take: its time outside the
   instance's experiment; for an initialized instance, another layout or other parameters. */
static FmuStatus check_against_instance(FmuInstance *inst, const char *function, const FmuSavedState *s)
{
    const ModelDefinition *m = inst->model;
    char a[FMU_REAL_TEXT], b[FMU_REAL_TEXT], c[FMU_REAL_TEXT];
    double tolerance = 8.0 * ulp(inst->start_time) + 8.0 * ulp(inst->stop_time) + 1e-9;
    if (s->time < inst->start_time - tolerance
        || (inst->stop_time_defined && s->time > inst->stop_time + tolerance)) {
        if (inst->stop_time_defined)
            return fmu_fail(inst, "%s: the state's time t = %s s lies outside this instance's experiment [%s, %s] s",
                            function, fmu_format_real(s->time, a, sizeof a),
                            fmu_format_real(inst->start_time, b, sizeof b), fmu_format_real(inst->stop_time, c, sizeof c));
        return fmu_fail(inst, "%s: the state's time t = %s s lies before this instance's startTime = %s s", function,
                        fmu_format_real(s->time, a, sizeof a), fmu_format_real(inst->start_time, b, sizeof b));
    }
    if (!(s->built && inst->built && !inst->build_stale))
        return FMU_OK;
    if (m->state_layout != NULL && m->state_layout(inst) != s->layout)
        return fmu_fail(inst, "%s: the state is of the model with %s = %d, this instance runs %s = %d", function,
                        m->state_layout_name, s->layout, m->state_layout_name, m->state_layout(inst));
    if (m->internal_size(inst) != s->n_internal)
        return fmu_fail(inst, "%s: the state holds %zu internal values, the model of this instance has %zu", function,
                        s->n_internal, m->internal_size(inst));
    for (size_t i = 0; i < m->n_variables; i++) {
        const VariableInfo *v = &m->variables[i];
        if (v->causality != CAUSALITY_PARAMETER)
            continue;
        int differs = 0;
        char was[FMU_REAL_TEXT + 256], is[FMU_REAL_TEXT + 256];
        switch (v->type) {
        case VAR_REAL:
            differs = memcmp(&s->reals[v->index], &inst->reals[v->index], sizeof(double)) != 0;
            fmu_format_real(s->reals[v->index], was, sizeof was);
            fmu_format_real(inst->reals[v->index], is, sizeof is);
            break;
        case VAR_INTEGER:
        case VAR_BOOLEAN: {
            const int *saved_values = v->type == VAR_INTEGER ? s->integers : s->booleans;
            const int *values = v->type == VAR_INTEGER ? inst->integers : inst->booleans;
            differs = saved_values[v->index] != values[v->index];
            snprintf(was, sizeof was, "%d", saved_values[v->index]);
            snprintf(is, sizeof is, "%d", values[v->index]);
            break;
        }
        case VAR_STRING:
            differs = strcmp(s->strings[v->index], inst->strings[v->index]) != 0;
            snprintf(was, sizeof was, "'%.250s'", s->strings[v->index]);
            snprintf(is, sizeof is, "'%.250s'", inst->strings[v->index]);
            break;
        }
        if (differs)
            return fmu_fail(inst, "%s: the state was taken with %s = %s, this instance was initialized with %s = %s: a "
                            "state restores into an instance of the same parameters, or into one not yet initialized",
                            function, v->name, was, v->name, is);
    }
    return FMU_OK;
}

FmuStatus fmu_state_set(FmuInstance *inst, const char *function, const FmuSavedState *s)
{
    const ModelDefinition *m = inst->model;
    if (s == NULL)
        return fmu_fail(inst, "%s: FMUstate is NULL", function);
    if (check_against_instance(inst, function, s) > FMU_WARNING)
        return FMU_ERROR;
    char **strings = calloc(m->n_strings + 1, sizeof(char *));
    if (strings == NULL)
        return fmu_fail(inst, "%s: out of memory", function);
    for (size_t i = 0; i < m->n_strings; i++)
        if ((strings[i] = copy_text(s->strings[i])) == NULL) {
            for (size_t k = 0; k < i; k++)
                free(strings[k]);
            free(strings);
            return fmu_fail(inst, "%s: out of memory", function);
        }
    int rebuild = s->built && !(inst->built && !inst->build_stale);
    if (!s->built)
        release_model(inst);
    copy_values(m, inst->reals, inst->integers, inst->booleans, s->reals, s->integers, s->booleans);
    free_strings(inst);
    for (size_t i = 0; i < m->n_strings; i++)
        inst->strings[i] = strings[i];
    free(strings);
    memcpy(inst->explicitly_set, s->explicitly_set, m->n_variables);
    inst->any_derivative = 0;
    for (size_t i = 0; i < m->n_inputs; i++) {
        inst->input_derivatives[i] = s->input_derivatives[i];
        inst->derivative_set[i] = s->derivative_set[i];
        inst->any_derivative |= s->derivative_set[i];
    }
    inst->time = s->time;
    inst->build_stale = !s->built;
    if (rebuild) {
        /* the instance takes the state's parameters: build its model from them */
        inst->build_stale = 1;
        if (ensure_built(inst) > FMU_WARNING)
            return FMU_ERROR;
        if ((m->state_layout != NULL && m->state_layout(inst) != s->layout) || m->internal_size(inst) != s->n_internal)
            return fmu_fail(inst, "%s: the model built from the state's parameters has %zu internal values, the state "
                            "holds %zu", function, m->internal_size(inst), s->n_internal);
    }
    if (s->built && s->n_internal > 0)
        m->set_internal(inst, s->internal);
    inst->state = s->state;
    inst->outputs_dirty = 1;
    return FMU_OK;
}

static size_t string_bytes(const FmuSavedState *s)
{
    size_t n = 0;
    for (size_t i = 0; i < s->model->n_strings; i++)
        n += strlen(s->strings[i]) + 1;
    return n;
}

static size_t doubles_of(const ModelDefinition *m, size_t n_internal)
{
    return m->n_reals + m->n_integers + m->n_booleans + m->n_variables + 2 * m->n_inputs + n_internal;
}

size_t fmu_state_serialized_size(const FmuSavedState *s)
{
    return s == NULL ? 0 : HEADER_SIZE + 8 * doubles_of(s->model, s->n_internal) + string_bytes(s);
}

FmuStatus fmu_state_size(FmuInstance *inst, const char *function, const FmuSavedState *saved, size_t *size)
{
    if (saved == NULL || size == NULL)
        return fmu_fail(inst, "%s: the FMU state or the size is NULL", function);
    *size = fmu_state_serialized_size(saved);
    return FMU_OK;
}

static void copy_field(unsigned char *field, size_t size, const char *text)
{
    memset(field, 0, size);
    size_t n = strlen(text);
    memcpy(field, text, n < size - 1 ? n : size - 1);
}

FmuStatus fmu_state_serialize(FmuInstance *inst, const char *function, const FmuSavedState *s,
                              unsigned char *bytes, size_t size)
{
    const ModelDefinition *m = inst->model;
    if (s == NULL || bytes == NULL)
        return fmu_fail(inst, "%s: FMUstate or the byte array is NULL", function);
    size_t need = fmu_state_serialized_size(s);
    if (size < need)
        return fmu_fail(inst, "%s: the state needs %zu bytes, the host gave %zu", function, need, size);
    memset(bytes, 0, need);
    memcpy(bytes + OFFSET_MAGIC, STATE_MAGIC, 4);
    put_u32(bytes + OFFSET_FORMAT, STATE_FORMAT);
    copy_field(bytes + OFFSET_GUID, GUID_FIELD, m->guid);
    copy_field(bytes + OFFSET_IDENTIFIER, IDENTIFIER_FIELD, m->model_identifier);
    put_u32(bytes + OFFSET_STATE, (uint32_t)s->state);
    put_u32(bytes + OFFSET_LAYOUT, (uint32_t)s->layout);
    put_u32(bytes + OFFSET_BUILT, (uint32_t)s->built);
    uint32_t counts[8] = {(uint32_t)m->n_reals, (uint32_t)m->n_integers, (uint32_t)m->n_booleans,
                          (uint32_t)m->n_strings, (uint32_t)string_bytes(s), (uint32_t)m->n_variables,
                          (uint32_t)m->n_inputs, (uint32_t)s->n_internal};
    for (int i = 0; i < 8; i++)
        put_u32(bytes + OFFSET_COUNTS + 4 * i, counts[i]);
    put_f64(bytes + OFFSET_TIME, s->time);
    unsigned char *p = bytes + HEADER_SIZE;
#define PUT(x) do { put_f64(p, (double)(x)); p += 8; } while (0)
    for (size_t i = 0; i < m->n_reals; i++) PUT(s->reals[i]);
    for (size_t i = 0; i < m->n_integers; i++) PUT(s->integers[i]);
    for (size_t i = 0; i < m->n_booleans; i++) PUT(s->booleans[i]);
    for (size_t i = 0; i < m->n_variables; i++) PUT(s->explicitly_set[i]);
    for (size_t i = 0; i < m->n_inputs; i++) PUT(s->input_derivatives[i]);
    for (size_t i = 0; i < m->n_inputs; i++) PUT(s->derivative_set[i]);
    for (size_t i = 0; i < s->n_internal; i++) PUT(s->internal[i]);
#undef PUT
    for (size_t i = 0; i < m->n_strings; i++) {
        size_t n = strlen(s->strings[i]) + 1;
        memcpy(p, s->strings[i], n);
        p += n;
    }
    return FMU_OK;
}

static int field_equals(const unsigned char *field, size_t size, const char *text)
{
    char copy[IDENTIFIER_FIELD + 1];
    memcpy(copy, field, size);
    copy[size] = '\0';
    return strcmp(copy, text) == 0;
}

static void field_text(const unsigned char *field, size_t size, char *out)
{
    memcpy(out, field, size);
    out[size] = '\0';
    for (size_t i = 0; out[i]; i++)
        if ((unsigned char)out[i] < 32 || (unsigned char)out[i] > 126)
            out[i] = '?';
}

/* n doubles that must be finite, from p; returns p after them, the first problem in *bad. */
static const unsigned char *read_finite(const unsigned char *p, size_t n, double *out, const char *what,
                                        const char **bad)
{
    for (size_t i = 0; i < n; i++, p += 8)
        if (!isfinite(out[i] = get_f64(p)) && *bad == NULL)
            *bad = what;
    return p;
}

/* n flags (doubles 0 or 1) into ints or bytes, from p; returns p after them. */
static const unsigned char *read_flags(const unsigned char *p, size_t n, int *ints, unsigned char *bytes,
                                       const char *what, const char **bad)
{
    for (size_t i = 0; i < n; i++, p += 8) {
        double x = get_f64(p);
        if (!(x == 0.0 || x == 1.0) && *bad == NULL)
            *bad = what;
        if (ints != NULL)
            ints[i] = x == 1.0;
        else
            bytes[i] = x == 1.0;
    }
    return p;
}

FmuStatus fmu_state_deserialize(FmuInstance *inst, const char *function, const unsigned char *bytes, size_t size,
                                FmuSavedState **saved)
{
    const ModelDefinition *m = inst->model;
    const char *id = m->model_identifier;
    if (saved == NULL || (bytes == NULL && size > 0))
        return fmu_fail(inst, "%s: FMUstate or the byte array is NULL", function);
    if (size < 8)
        return fmu_fail(inst, "%s: %zu bytes are not an FMU state of this project", function, size);
    if (memcmp(bytes, PYTHONFMU_STATE_MAGIC, 4) == 0)
        return fmu_fail(inst, "%s: not an FMU state of this FMU: it is a state of the pythonfmu flavour of an FMU "
                        "(magic bytes RCFS); the native %s reads only the states of the native flavour (RCNS)",
                        function, id);
    if (memcmp(bytes, STATE_MAGIC, 4) != 0)
        return fmu_fail(inst, "%s: not an FMU state of this project (wrong magic bytes)", function);
    uint32_t format = get_u32(bytes + OFFSET_FORMAT);
    if (format != STATE_FORMAT)
        return fmu_fail(inst, "%s: state format %u is not supported (this FMU reads format %u)", function, format,
                        STATE_FORMAT);
    if (size < HEADER_SIZE)
        return fmu_fail(inst, "%s: a state of %zu bytes is shorter than its header (%d bytes)", function, size,
                        HEADER_SIZE);
    char text[IDENTIFIER_FIELD + 1];
    if (!field_equals(bytes + OFFSET_IDENTIFIER, IDENTIFIER_FIELD, id)) {
        field_text(bytes + OFFSET_IDENTIFIER, IDENTIFIER_FIELD, text);
        return fmu_fail(inst, "%s: not an FMU state of this FMU: it is a state of '%s', not of '%s'", function, text, id);
    }
    if (!field_equals(bytes + OFFSET_GUID, GUID_FIELD, m->guid)) {
        field_text(bytes + OFFSET_GUID, GUID_FIELD, text);
        return fmu_fail(inst, "%s: not an FMU state of this FMU: it is a state of another version of %s (GUID %s, "
                        "this FMU's is %s)", function, id, text, m->guid);
    }
    uint32_t counts[8];
    for (int i = 0; i < 8; i++)
        counts[i] = get_u32(bytes + OFFSET_COUNTS + 4 * i);
    if (counts[COUNT_REALS] != m->n_reals || counts[COUNT_INTEGERS] != m->n_integers
        || counts[COUNT_BOOLEANS] != m->n_booleans || counts[COUNT_STRINGS] != m->n_strings
        || counts[COUNT_VARIABLES] != m->n_variables || counts[COUNT_INPUTS] != m->n_inputs)
        return fmu_fail(inst, "%s: not an FMU state of this FMU: it holds %u Real, %u Integer, %u Boolean and %u "
                        "String values of %u variables, %s has %zu, %zu, %zu and %zu of %zu", function,
                        counts[COUNT_REALS], counts[COUNT_INTEGERS], counts[COUNT_BOOLEANS], counts[COUNT_STRINGS],
                        counts[COUNT_VARIABLES], id, m->n_reals, m->n_integers, m->n_booleans, m->n_strings,
                        m->n_variables);
    uint32_t state = get_u32(bytes + OFFSET_STATE);
    if (!(state == FMU_STATE_INSTANTIATED || state == FMU_STATE_INITIALIZATION_MODE
          || state == FMU_STATE_STEP_COMPLETE || state == FMU_STATE_TERMINATED || state == FMU_STATE_ERROR))
        return fmu_fail(inst, "%s: not an FMU state of this FMU: state code %u is not a state an FMU state holds",
                        function, state);
    uint32_t built = get_u32(bytes + OFFSET_BUILT);
    if (built > 1 || (!built && counts[COUNT_INTERNAL] != 0))
        return fmu_fail(inst, "%s: not an FMU state of this FMU: its model flag is %u with %u internal values",
                        function, built, counts[COUNT_INTERNAL]);
    if (!built && (state == FMU_STATE_STEP_COMPLETE || state == FMU_STATE_TERMINATED))
        return fmu_fail(inst, "%s: not an FMU state of this FMU: a state in '%s' must hold the model's internal state",
                        function, fmu_state_name(inst, (FmuLifeState)state));
    size_t n_doubles = doubles_of(m, counts[COUNT_INTERNAL]);
    size_t expected = HEADER_SIZE + 8 * n_doubles + counts[COUNT_STRING_BYTES];
    if (counts[COUNT_INTERNAL] > (1u << 24) || size != expected)
        return fmu_fail(inst, "%s: the header lists %zu bytes, the state holds %zu", function, expected, size);

    FmuSavedState *s = saved_new(m, counts[COUNT_INTERNAL]);
    if (s == NULL)
        return fmu_fail(inst, "%s: out of memory", function);
    s->state = (FmuLifeState)state;
    s->layout = (int)get_u32(bytes + OFFSET_LAYOUT);
    s->built = (int)built;
    s->time = get_f64(bytes + OFFSET_TIME);
    const unsigned char *p = bytes + HEADER_SIZE;
    const char *bad = NULL;
    if (!isfinite(s->time))
        bad = "its time is not a finite number";
    p = read_finite(p, m->n_reals, s->reals, "a Real value is not a finite number", &bad);
    for (size_t i = 0; i < m->n_integers; i++, p += 8) {
        double x = get_f64(p);
        if (!(x == floor(x) && x >= -2147483648.0 && x <= 2147483647.0)) {
            bad = bad ? bad : "an Integer value is not a 32-bit integer";
            x = 0.0;
        }
        s->integers[i] = (int)x;
    }
    p = read_flags(p, m->n_booleans, s->booleans, NULL, "a Boolean value is not 0 or 1", &bad);
    p = read_flags(p, m->n_variables, NULL, s->explicitly_set, "a flag of the explicitly set variables is not 0 or 1",
                   &bad);
    p = read_finite(p, m->n_inputs, s->input_derivatives, "an input derivative is not a finite number", &bad);
    p = read_flags(p, m->n_inputs, NULL, s->derivative_set, "a flag of the input derivatives is not 0 or 1", &bad);
    p = read_finite(p, s->n_internal, s->internal, "an internal value is not a finite number", &bad);
    /* the strings: exactly n_strings NUL-terminated ones */
    const unsigned char *end = bytes + size;
    for (size_t i = 0; i < m->n_strings && !bad; i++) {
        const unsigned char *nul = memchr(p, '\0', (size_t)(end - p));
        if (nul == NULL) {
            bad = "its strings are not NUL-terminated";
            break;
        }
        if ((s->strings[i] = copy_text((const char *)p)) == NULL) {
            fmu_state_free(s);
            return fmu_fail(inst, "%s: out of memory", function);
        }
        p = nul + 1;
    }
    if (!bad && p != end)
        bad = "its strings do not fill the state";
    if (bad) {
        fmu_state_free(s);
        return fmu_fail(inst, "%s: not an FMU state of this FMU: %s", function, bad);
    }
    if (check_against_instance(inst, function, s) > FMU_WARNING) {
        fmu_state_free(s);
        return FMU_ERROR;
    }
    if (*saved != NULL && (*saved)->model == m) {   /* overwrite in place: the host keeps its pointer */
        saved_clear(*saved);
        **saved = *s;
        free(s);
    } else {
        *saved = s;
    }
    return FMU_OK;
}
