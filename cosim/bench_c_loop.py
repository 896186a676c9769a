"""The floors of `make bench` for compiled FMUs, as C programs over the native models.

`CLoop`: the bench's hand loop (the same fmi2GetReal, fmi2SetReal and fmi2DoStep calls of a
Gauss-Seidel macro step, no checks, no copies, no recording) as a C program that loads the
native FMUs' binaries with dlopen. No master and no Python: what a macro step of these FMUs
costs to any host that makes the calls of the coupling. Like the hand loop it moves no value
between the FMUs (each call has its own array): the calls and the work they do are the coupled
system's (a step costs the same whatever the values), the values are not.

`PlainCLoop`: the same arithmetic with no FMI at all, the floor of the arithmetic. The native
models' C (fmus/c/models, generated, numerics, track, and the runtime core fmu_runtime.c for
the instance data and messages; no FMI shim, no FMI header) compiled into one program, each
model's definition renamed (`-Dfmu_model_definition=<stem>_definition`); per macro step it
calls each model's `calculate_outputs` where the plan reads (when an input or the state
changed since, as the runtime does), copies every connected output into its input between
the instances' `reals` arrays, then calls every `do_step`: the coupled Gauss-Seidel step,
values and all (tests/native_c/test_plain_c_loop.py: equal bit for bit to our master's).

Both programs are written from a `cosim.bench.Loaded` system (its call plan, value references,
connections and start values as C tables), compiled with the system C compiler and return the
seconds per macro step they measure: instantiate and initialize untimed, then `steps` macro
steps timed with CLOCK_MONOTONIC.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

PROGRAM = r"""
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

typedef struct {
    const char *binary, *identifier, *guid, *resources;
    void *handle;
    fmi2Component c;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2GetRealTYPE *get;
    fmi2SetRealTYPE *set;
    fmi2SetIntegerTYPE *set_int;
    fmi2DoStepTYPE *step;
    fmi2FreeInstanceTYPE *free_;
} Fmu;

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    (void)e; (void)c;
    if (s >= fmi2Warning) {
        va_list args;
        va_start(args, m);
        fprintf(stderr, "%s: ", n);
        vfprintf(stderr, m, args);
        fprintf(stderr, "\n");
        va_end(args);
    }
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static void *symbol(Fmu *f, const char *name)
{
    void *p = dlsym(f->handle, name);
    if (p == NULL) {
        fprintf(stderr, "%s: no %s\n", f->binary, name);
        exit(2);
    }
    return p;
}

TABLES

int main(int argc, char **argv)
{
    long steps = argc > 1 ? atol(argv[1]) : 1000;
    for (int i = 0; i < N_FMUS; i++) {
        Fmu *f = &FMUS[i];
        f->handle = dlopen(f->binary, RTLD_NOW | RTLD_LOCAL);
        if (f->handle == NULL) {
            fprintf(stderr, "%s\n", dlerror());
            return 2;
        }
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(f, "fmi2Instantiate");
        f->setup = (fmi2SetupExperimentTYPE *)symbol(f, "fmi2SetupExperiment");
        f->enter = (fmi2EnterInitializationModeTYPE *)symbol(f, "fmi2EnterInitializationMode");
        f->exit_ = (fmi2ExitInitializationModeTYPE *)symbol(f, "fmi2ExitInitializationMode");
        f->get = (fmi2GetRealTYPE *)symbol(f, "fmi2GetReal");
        f->set = (fmi2SetRealTYPE *)symbol(f, "fmi2SetReal");
        f->set_int = (fmi2SetIntegerTYPE *)symbol(f, "fmi2SetInteger");
        f->step = (fmi2DoStepTYPE *)symbol(f, "fmi2DoStep");
        f->free_ = (fmi2FreeInstanceTYPE *)symbol(f, "fmi2FreeInstance");
        f->c = instantiate(f->identifier, fmi2CoSimulation, f->guid, f->resources, &CALLBACKS, fmi2False, fmi2False);
        if (f->c == NULL || f->setup(f->c, fmi2False, 0.0, START_TIME, fmi2True, STOP_TIME) != fmi2OK)
            return 3;
    }
    for (size_t k = 0; k < N_STARTS; k++) {
        const Start *s = &STARTS[k];
        Fmu *f = &FMUS[s->fmu];
        fmi2Integer i = (fmi2Integer)s->value;
        fmi2Status status = s->integer ? f->set_int(f->c, &s->vr, 1, &i) : f->set(f->c, &s->vr, 1, &s->value);
        if (status != fmi2OK)
            return 4;
    }
    for (int i = 0; i < N_FMUS; i++)
        if (FMUS[i].enter(FMUS[i].c) != fmi2OK || FMUS[i].exit_(FMUS[i].c) != fmi2OK)
            return 5;
    double t = START_TIME;
    int failed = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < steps; k++) {
        for (size_t j = 0; j < N_CALLS; j++) {
            const Call *c = &CALLS[j];
            Fmu *f = &FMUS[c->fmu];
            failed |= c->set ? f->set(f->c, c->vr, c->n, c->values) : f->get(f->c, c->vr, c->n, c->values);
        }
        for (int i = 0; i < N_FMUS; i++)
            failed |= FMUS[i].step(FMUS[i].c, t, STEP, fmi2True);
        t += STEP;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    for (int i = 0; i < N_FMUS; i++)
        FMUS[i].free_(FMUS[i].c);
    if (failed)
        return 6;
    printf("%.17g\n", ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / (double)steps);
    return 0;
}
"""


PLAIN_PROGRAM = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmu_runtime.h"

typedef struct {
    const ModelDefinition *model;
    const char *name, *resources;
    FmuInstance *inst;
    int dirty;   /* an input or the state changed since the outputs were computed (the runtime's outputs_dirty) */
} Fmu;

TABLES

static void log_message(const FmuInstance *inst, FmuStatus status, const char *category, const char *message)
{
    (void)status;
    (void)category;
    fprintf(stderr, "%s: %s\n", inst->instance_name, message);
}

/* What the runtime's messages call things; no FMI function exists in this program. */
static const FmuApi API = {.type_names = {"Real", "Integer", "Boolean", "String"}, .instantiate = "instantiate",
                           .set_debug_logging = "logging", .reset = "reset", .experiment = "the experiment",
                           .resource_location_is_uri = 0};

static double *real_of(const Fmu *f, unsigned int vr)
{
    const VariableInfo *v = fmu_variable(f->inst, vr);
    if (v == NULL || v->type != VAR_REAL) {
        fprintf(stderr, "%s: no Real variable of value reference %u\n", f->name, vr);
        exit(2);
    }
    return &f->inst->reals[v->index];
}

/* Per set call, where each input is and where its source output is (resolved untimed). */
static double **TO[N_CALLS], **FROM[N_CALLS];

/* The exchange of one communication point, by the plan: a read computes the outputs (if
   anything changed since), a write copies the connected outputs into the inputs. */
static int exchange(void)
{
    int failed = 0;
    for (size_t j = 0; j < N_CALLS; j++) {
        const Call *c = &CALLS[j];
        Fmu *f = &FMUS[c->fmu];
        if (c->set) {
            for (size_t i = 0; i < c->n; i++)
                *TO[j][i] = *FROM[j][i];
            f->dirty = 1;
        } else if (f->dirty) {
            failed |= f->model->calculate_outputs(f->inst) > FMU_WARNING;
            f->dirty = 0;
        }
    }
    return failed;
}

int main(int argc, char **argv)
{
    long steps = argc > 1 ? atol(argv[1]) : 1000;
    for (int i = 0; i < N_FMUS; i++) {
        Fmu *f = &FMUS[i];
        f->inst = fmu_instance_new(f->model, &API, f->name, f->resources, log_message, NULL, NULL, 0);
        if (f->inst == NULL)
            return 3;
        f->inst->start_time = f->inst->time = START_TIME;
        f->inst->stop_time = STOP_TIME;
        f->inst->stop_time_defined = 1;
    }
    for (size_t k = 0; k < N_STARTS; k++) {   /* as a set before initialization: explicitly set */
        const Start *s = &STARTS[k];
        Fmu *f = &FMUS[s->fmu];
        const VariableInfo *v = fmu_variable(f->inst, s->vr);
        if (v == NULL)
            return 4;
        if (v->type == VAR_REAL)
            f->inst->reals[v->index] = s->value;
        else if (v->type == VAR_INTEGER)
            f->inst->integers[v->index] = (int)s->value;
        else if (v->type == VAR_BOOLEAN)
            f->inst->booleans[v->index] = s->value != 0.0;
        else
            return 4;
        f->inst->explicitly_set[v - f->model->variables] = 1;
    }
    for (int i = 0; i < N_FMUS; i++) {
        Fmu *f = &FMUS[i];
        if (f->model->build(f->inst) > FMU_WARNING)
            return 5;
        f->inst->built = 1;   /* so that fmu_instance_free releases the model data */
        f->dirty = 1;
    }
    for (size_t j = 0; j < N_CALLS; j++) {
        const Call *c = &CALLS[j];
        if (!c->set)
            continue;
        TO[j] = malloc(c->n * sizeof *TO[j]);
        FROM[j] = malloc(c->n * sizeof *FROM[j]);
        if (TO[j] == NULL || FROM[j] == NULL)
            return 3;
        for (size_t i = 0; i < c->n; i++) {
            TO[j][i] = real_of(&FMUS[c->fmu], c->vr[i]);
            FROM[j][i] = real_of(&FMUS[c->source_fmu[i]], c->source_vr[i]);
        }
    }
    int failed = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < steps; k++) {
        double t = START_TIME + (double)k * STEP;   /* the master's grid: start + k h, rounded once */
        failed |= exchange();
        for (int i = 0; i < N_FMUS; i++) {
            Fmu *f = &FMUS[i];
            failed |= f->model->do_step(f->inst, STEP, NULL, NULL) > FMU_WARNING;
            f->inst->time = t + STEP;   /* where fmu_do_step leaves it */
            f->dirty = 1;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    failed |= exchange();   /* the outputs at the last communication point, untimed */
    if (failed)
        return 6;
    printf("%.17g\n", ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / (double)steps);
    for (size_t j = 0; j < N_CALLS; j++)   /* every output the plan reads: "component vr value" */
        if (!CALLS[j].set)
            for (size_t i = 0; i < CALLS[j].n; i++)
                printf("%s %u %.17g\n", FMUS[CALLS[j].fmu].name, CALLS[j].vr[i],
                       *real_of(&FMUS[CALLS[j].fmu], CALLS[j].vr[i]));
    for (int i = 0; i < N_FMUS; i++)
        fmu_instance_free(FMUS[i].inst);
    return 0;
}
"""


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _source(program: str, loaded, fmu_rows: list[str], prelude: tuple[str, ...] = ()) -> str:
    """`program` with its tables for `loaded` (cosim.bench.Loaded): `fmu_rows` (one initializer
    of the program's Fmu per instance, in `loaded.instances` order), the start values, the call
    plan with each input's source output (the .ssd's connections), the experiment."""
    from .engine.master import input_sources
    names = list(loaded.instances)
    starts, calls = [], []
    tables = ["/* a call of the plan; a set's inputs are driven by the outputs source_vr of source_fmu */",
              "typedef struct { int fmu, set; size_t n; const unsigned int *vr; double *values;",
              "                 const int *source_fmu; const unsigned int *source_vr; } Call;",
              "typedef struct { int fmu, integer; unsigned int vr; double value; } Start;", *prelude]
    for i, name in enumerate(names):
        types = {v.name: v for v in loaded.instances[name].md.modelVariables}
        for variable, value in loaded.start_values[name].items():
            v = types[variable]
            if v.type not in ("Real", "Integer", "Boolean", "Enumeration"):
                raise ValueError(f"the C loops of the bench set no {v.type} start value "
                                 f"({name}.{variable} = {value!r}); allowed: Real, Integer, Boolean, Enumeration")
            starts.append(f"    {{{i}, {int(v.type != 'Real')}, {v.valueReference}u, {float(value)!r}}},")
    sources = input_sources(loaded.system)
    for j, (component, kind, vrs) in enumerate(loaded.plan):
        tables.append(f"static const unsigned int VR{j}[] = {{{', '.join(f'{vr}u' for vr in vrs)}}};")
        tables.append(f"static double VALUES{j}[{len(vrs)}];")
        source = "NULL, NULL"
        if kind == "set":
            by_vr = {v.valueReference: v.name for v in loaded.instances[component].md.modelVariables
                     if v.type == "Real"}
            src = [sources[component, by_vr[vr]] for vr in vrs]
            tables.append(f"static const int SOURCE_FMU{j}[] = {{{', '.join(str(names.index(c)) for c, _ in src)}}};")
            tables.append(f"static const unsigned int SOURCE_VR{j}[] = "
                          f"{{{', '.join(f'{loaded.instances[c].vr(o)}u' for c, o in src)}}};")
            source = f"SOURCE_FMU{j}, SOURCE_VR{j}"
        calls.append(f"    {{{names.index(component)}, {int(kind == 'set')}, {len(vrs)}, VR{j}, VALUES{j}, {source}}},")
    system = loaded.system
    tables += [f"#define N_FMUS {len(names)}", "static Fmu FMUS[N_FMUS] = {", *fmu_rows, "};",
               f"#define N_STARTS {len(starts)}", f"static const Start STARTS[{max(len(starts), 1)}] = {{",
               *(starts or ["    {0, 0, 0u, 0.0},"]), "};",
               f"#define N_CALLS {len(calls)}", "static const Call CALLS[N_CALLS] = {", *calls, "};",
               f"#define START_TIME {float(system.start_time)!r}", f"#define STOP_TIME {float(system.stop_time)!r}",
               f"#define STEP {float(system.step_size)!r}"]
    return program.replace("TABLES", "\n".join(tables))


def program_source(loaded) -> str:
    """The FMI C program for the FMUs, start values and call plan of `loaded` (cosim.bench.Loaded)."""
    rows = []
    for name, inst in loaded.instances.items():
        md = inst.md
        binary = inst.unzip_dir / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        resources = (inst.unzip_dir / "resources").as_uri()
        rows.append(f"    {{{_c_string(str(binary))}, {_c_string(name)}, {_c_string(md.guid)}, "
                    f"{_c_string(resources)}}},")
    return _source(PROGRAM, loaded, rows)


def native_models(loaded) -> dict:
    """component -> its fmus.c.build.NativeModel (the model identifier's); a clear error for
    an FMU that is not one of the project's native models."""
    from fmus.c.build import NATIVE_MODELS
    known = {m.model_identifier: m for m in NATIVE_MODELS}
    out = {}
    for name, inst in loaded.instances.items():
        identifier = inst.md.coSimulation.modelIdentifier
        if identifier not in known:
            raise ValueError(f"the plain C loop compiles the native models' C: component {name!r} is "
                             f"{identifier!r}, allowed: {sorted(known)}")
        out[name] = known[identifier]
    return out


def plain_program_source(loaded) -> str:
    """The no-FMI C program for the models, start values and plan of `loaded` (cosim.bench.Loaded)."""
    models = native_models(loaded)
    rows = [f"    {{&{models[name].stem}_definition, {_c_string(name)}, "
            f"{_c_string(str(inst.unzip_dir / 'resources'))}, NULL, 0}},"
            for name, inst in loaded.instances.items()]
    definitions = tuple(f"extern const ModelDefinition {m.stem}_definition;" for m in dict.fromkeys(models.values()))
    return _source(PLAIN_PROGRAM, loaded, rows, definitions)


def _compiler() -> str:
    from fmus.c.build import LINUX64, find_compiler
    cc = find_compiler(LINUX64)
    if cc is None:
        raise RuntimeError("no C compiler for the C loops of the bench (tried $CC, gcc, cc)")
    return cc


def _compile(command: list[str], what: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {what} failed:\n$ {' '.join(command)}\n{done.stderr}")


class _Program:
    """A compiled loop (`exe`): `per_step(steps)` runs it once."""

    what = "a C loop"
    exe: Path

    def _run(self, steps: int) -> list[str]:
        done = subprocess.run([str(self.exe), str(steps)], capture_output=True, text=True, timeout=600)
        if done.returncode != 0:
            raise RuntimeError(f"{self.what} failed (exit {done.returncode}): {done.stderr}")
        return done.stdout.splitlines()

    def per_step(self, steps: int) -> float:
        return float(self._run(steps)[0])


class CLoop(_Program):
    """The compiled FMI C loop of one `Loaded` system."""

    what = "the C loop"

    def __init__(self, loaded, work: Path):
        from fmus.c.build import fmi_headers_dir
        work.mkdir(parents=True, exist_ok=True)
        source = work / "c_loop.c"
        source.write_text(program_source(loaded))
        self.exe = work / "c_loop"
        _compile([_compiler(), "-std=c99", "-O2", "-Wall", f"-I{fmi_headers_dir()}", str(source), "-o",
                  str(self.exe), "-ldl"], self.what)


class PlainCLoop(_Program):
    """The compiled no-FMI C loop of one `Loaded` system of native FMUs: `per_step(steps)` runs
    it once, `run(steps)` also returns the outputs the plan reads at the last communication
    point, {(component, value reference): value}."""

    what = "the plain C loop"

    def __init__(self, loaded, work: Path):
        from fmus.c.build import FMI2, LINUX64, MODELS, arithmetic_flags, guid_header, source_files
        cc, flags = _compiler(), [*arithmetic_flags(LINUX64), "-Wall"]   # the FMUs' own arithmetic
        work.mkdir(parents=True, exist_ok=True)
        guids = {model: loaded.instances[c].md.guid for c, model in native_models(loaded).items()}
        # Each FMU's sources/ but the FMI shim and headers: its model file compiled alone with its
        # definition renamed, the rest (runtime core, numerics, generated code, track library) once.
        files = [f for model in guids for f in source_files(model, FMI2)
                 if f.name != FMI2.shim and f.name not in FMI2.headers]
        includes = list(dict.fromkeys(f"-I{f.parent}" for f in files if f.suffix == ".h"))
        shared = list(dict.fromkeys(str(f) for f in files if f.suffix == ".c" and f.parent != MODELS))
        objects = []
        for model, guid in guids.items():
            (work / model.stem).mkdir(exist_ok=True)
            (work / model.stem / "fmu_guid.h").write_text(guid_header(guid))
            objects.append(str(work / f"{model.stem}.o"))
            _compile([cc, *flags, f"-Dfmu_model_definition={model.stem}_definition", f"-I{work / model.stem}",
                      *includes, "-c", str(MODELS / f"{model.stem}.c"), "-o", objects[-1]],
                     f"{self.what} ({model.stem}.c)")
        main = work / "plain_c_loop.c"
        main.write_text(plain_program_source(loaded))
        self.exe = work / "plain_c_loop"
        _compile([cc, *flags, *includes, str(main), *shared, *objects, "-o", str(self.exe), "-lm"], self.what)

    def run(self, steps: int) -> tuple[float, dict[tuple[str, int], float]]:
        first, *rest = self._run(steps)
        outputs = {}
        for line in rest:
            component, vr, value = line.split()
            outputs[component, int(vr)] = float(value)
        return float(first), outputs
