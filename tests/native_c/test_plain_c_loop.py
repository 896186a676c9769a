"""The bench's plain C loop (`cosim.bench_c_loop.PlainCLoop`: the native models' C called
directly, no FMI) computes the coupled Gauss-Seidel step our master computes on the native FMUs."""
from __future__ import annotations

import numpy as np

from cosim.bench import Loaded
from cosim.bench_c_loop import PlainCLoop
from cosim.engine.master import RunConfig, run
from cosim.study.model.system import rail_vehicle_system, write_system_ssp

STEPS = 300
STEP_S = 1e-3


def test_the_plain_c_loop_computes_what_our_master_computes_on_the_native_fmus(native_fmu_dir, tmp_path):
    """Every output the plan reads (all 65: track, plant, controller) after 300 macro steps of
    1 ms, against the master's record at 0.3 s. Equal bit for bit, no tolerance: the same C
    sources with the FMUs' arithmetic flags (-O2 -ffp-contract=off, no fast math: every
    operation rounded as written, whatever is inlined), values copied and never recomputed,
    the master's time grid start + k h; a difference is a different computation (a missed
    connection, a stale output, a step too many), not rounding."""
    system = rail_vehicle_system(stop_time_s=STEPS * STEP_S, step_size_s=STEP_S)
    ssp_path = write_system_ssp(native_fmu_dir, tmp_path / "short.ssp", system)
    loaded = Loaded(ssp_path, tmp_path / "loaded")
    try:
        _, outputs = PlainCLoop(loaded, tmp_path / "plain").run(STEPS)
        names = {(c, inst.vr(n)): f"{c}.{n}" for c, inst in loaded.instances.items() for n in loaded.outputs[c]}
    finally:
        loaded.close()
    result = run(RunConfig(ssp_path, algorithm="gauss-seidel", progress=False))
    assert result.status == "complete" and result.time[-1] == STEPS * STEP_S, result.error
    assert sorted(names[k] for k in outputs) == sorted(result.names)
    ours = np.array([outputs[k] for k in outputs])
    master = np.array([result.column(names[k])[-1] for k in outputs])
    # not equal by being idle: the track moves the plant, the plant the controller
    plant, controller = ([v for k, v in outputs.items() if k[0] == c] for c in ("plant", "controller"))
    assert np.count_nonzero(plant) > 30 and np.count_nonzero(controller) == 2
    differ = [f"{names[k]}: {a!r} != {b!r}" for k, a, b in zip(outputs, ours, master) if a != b]
    assert differ == []
