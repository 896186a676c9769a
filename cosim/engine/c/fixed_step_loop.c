/*
 * The fixed-step loop of cosim.engine.execution in C: the macro steps of a block, each followed
 * by the algorithm's exchange plan (fmi2GetReal, fmi2SetReal, fmi2SetRealInputDerivatives on
 * the signal buffer) and a copy of the buffer into the block's table, with no Python call in
 * between. cosim/engine/compiled.py builds the plan from the algorithm's bound operations and
 * hands the observers the table after the block.
 *
 * The arithmetic is the Python loop's, operation for operation (compiled with
 * -ffp-contract=off), so that the two give the same numbers bit for bit:
 *   - the time of point `count` is start + count * base [s];
 *   - an input's derivative is (value now - value at the previous point) / (t - t previous),
 *     0 at the first point and when the time did not advance.
 * A call that returns more than fmi2Warning ends the block there, and so does a signal that is
 * outside its range [lo, hi] (the divergence watch's test, lo <= v <= hi, false for NaN): that
 * point is the block's last row.
 */
#include <stddef.h>
#include <string.h>

typedef int (*GetReal)(void *, const unsigned int *, size_t, double *);
typedef int (*SetReal)(void *, const unsigned int *, size_t, const double *);
typedef int (*SetRealInputDerivatives)(void *, const unsigned int *, size_t, const int *, const double *);
typedef int (*DoStep)(void *, double, double, int);

enum { READ = 0, WRITE = 1, WRITE_DERIVATIVES = 2 };
enum { COMPLETE = 0, FAILED_STEP = 1, FAILED_EXCHANGE = 2, OUT_OF_RANGE = 3 };
#define FMI2_WARNING 1

/* One operation of the exchange plan; laid out as cosim/engine/compiled.py's ctypes Structure. */
typedef struct {
    int kind;                   /* READ, WRITE or WRITE_DERIVATIVES */
    void *function;             /* the FMI function */
    void *instance;             /* its fmi2Component */
    size_t n;                   /* variables */
    const unsigned int *vr;     /* their value references */
    const ptrdiff_t *slot;      /* READ: where each goes in the signal buffer; else where it comes from */
    double *values;             /* n values: the call's argument */
    const int *order;           /* WRITE_DERIVATIVES: n ones */
    double *previous;           /* WRITE_DERIVATIVES: the sources at the previous point */
    double *last_time;          /* WRITE_DERIVATIVES: that point's time [s] (NaN: none yet) */
} Operation;

typedef struct {
    void *function;             /* fmi2DoStep */
    void *instance;
} Stepper;

typedef struct {
    size_t n_operations;
    Operation *operations;
    size_t n_steppers;
    Stepper *steppers;
    size_t n_signals;
    double *signals;            /* the signal buffer (the coupling's own array) */
    const double *lo, *hi;      /* n_signals bounds, or NULL: no range test */
} Plan;

/* What ended a block: `kind` (COMPLETE, ...), `which` (the operation or stepper), its FMI status
 * and the time [s] of the call (a step's start; an exchange's point); `rows` written. */
typedef struct {
    int kind;
    int which;
    int status;
    double time;
    long long rows;
} Ending;

static int exchange(const Plan *plan, double t, Ending *ending)
{
    for (size_t i = 0; i < plan->n_operations; i++) {
        Operation *op = &plan->operations[i];
        int status;
        if (op->kind == READ) {
            status = ((GetReal)op->function)(op->instance, op->vr, op->n, op->values);
            if (status > FMI2_WARNING)
                goto failed;
            for (size_t j = 0; j < op->n; j++)
                plan->signals[op->slot[j]] = op->values[j];
        } else if (op->kind == WRITE) {
            for (size_t j = 0; j < op->n; j++)
                op->values[j] = plan->signals[op->slot[j]];
            status = ((SetReal)op->function)(op->instance, op->vr, op->n, op->values);
            if (status > FMI2_WARNING)
                goto failed;
        } else {
            const int advanced = t > *op->last_time;   /* false at the first point (NaN) */
            for (size_t j = 0; j < op->n; j++) {
                const double current = plan->signals[op->slot[j]];
                op->values[j] = advanced ? (current - op->previous[j]) / (t - *op->last_time) : 0.0;
                op->previous[j] = current;
            }
            *op->last_time = t;
            status = ((SetRealInputDerivatives)op->function)(op->instance, op->vr, op->n, op->order, op->values);
            if (status > FMI2_WARNING)
                goto failed;
        }
        continue;
    failed:
        ending->kind = FAILED_EXCHANGE;
        ending->which = (int)i;
        ending->status = status;
        ending->time = t;
        return 0;
    }
    return 1;
}

/* Up to `steps` macro steps of `base` [s] from point `count` (time start + count * base).
 * Row k of `times` and `table` (n_signals wide) gets the point after step k. Returns the rows
 * written; `ending` says why the block ended. */
static long long block(const Plan *plan, double start, double base, long long count, long long steps,
                       double *times, double *table, Ending *ending)
{
    ending->kind = COMPLETE;
    for (long long k = 0; k < steps; k++) {
        const double t = start + (double)count * base;
        for (size_t i = 0; i < plan->n_steppers; i++) {
            const Stepper *s = &plan->steppers[i];
            const int status = ((DoStep)s->function)(s->instance, t, base, 1);
            if (status > FMI2_WARNING) {
                ending->kind = FAILED_STEP;
                ending->which = (int)i;
                ending->status = status;
                ending->time = t;
                return k;
            }
        }
        count++;
        const double now = start + (double)count * base;
        if (!exchange(plan, now, ending))
            return k;
        times[k] = now;
        memcpy(table + k * plan->n_signals, plan->signals, plan->n_signals * sizeof(double));
        if (plan->lo != NULL) {
            for (size_t i = 0; i < plan->n_signals; i++) {
                const double v = plan->signals[i];
                if (!(plan->lo[i] <= v && v <= plan->hi[i])) {
                    ending->kind = OUT_OF_RANGE;
                    ending->which = (int)i;
                    ending->time = now;
                    return k + 1;
                }
            }
        }
    }
    return steps;
}

/* `block`, its rows also kept in `ending->rows`: a Python caller whose interpreter raised on the
 * way back (a pending SIGINT) loses the return value, not the rows. */
__attribute__((visibility("default")))
long long cosim_fixed_steps(const Plan *plan, double start, double base, long long count, long long steps,
                            double *times, double *table, Ending *ending)
{
    ending->rows = block(plan, start, base, count, steps, times, table, ending);
    return ending->rows;
}
