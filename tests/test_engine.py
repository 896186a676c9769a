"""The engine's pieces on their own: the exchange plans, a new coupling algorithm as a new class,
observers and manipulators, and the monolithic reference on a system other than RailVehicle."""
from __future__ import annotations

import re
import zipfile
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.engine import ssp
from cosim.engine.algorithms import ALGORITHMS, Coupling, GaussSeidel, Read, Write, gauss_seidel_plan
from cosim.engine.master import RunConfig, run
from cosim.engine.observers import Observer, SignalOverride
from cosim.study.evaluation.reference import run_reference
from cosim.study.model.system import CONTROLLER, PLANT, SOURCES, TRACK, connections, rail_vehicle_system, write_system_ssp
from test_replace import edited_copy


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


# --- plans, on stand-in slaves (no FMU) -----------------------------------------------------

class _Stub:
    """Just what Coupling reads of a slave: variables with value references, direct inputs."""

    def __init__(self, inputs, outputs):   # outputs: {name: set of inputs it depends on directly}
        names = list(inputs) + list(outputs)
        self.variables = {n: SimpleNamespace(valueReference=i, unit="1") for i, n in enumerate(names)}
        self._outputs = outputs

    def real_outputs(self):
        return list(self._outputs)

    def direct_inputs(self):
        return {o: set(d) for o, d in self._outputs.items()}


def _coupling(stubs, wires):
    return Coupling(stubs, {(dst, di): (src, so) for src, so, dst, di in wires})


def test_gauss_seidel_plans_along_the_declared_dependencies():
    # track -> plant; plant's state output v -> controller; controller's feedthrough F -> plant,
    # whose acceleration depends on F directly.
    stubs = {"track": _Stub([], {"y": set()}),
             "plant": _Stub(["y", "F"], {"v": set(), "a": {"F"}}),
             "controller": _Stub(["v"], {"F": {"v"}})}
    coupling = _coupling(stubs, [("track", "y", "plant", "y"), ("plant", "v", "controller", "v"),
                                 ("controller", "F", "plant", "F")])
    plan, broken = gauss_seidel_plan(coupling)
    assert plan == [Read("track", ("y",)), Read("plant", ("v",)), Write("track"), Write("controller"),
                    Read("controller", ("F",)), Write("plant"), Read("plant", ("a",))]
    assert broken == []


def test_an_algebraic_loop_is_broken_at_the_first_component_and_reported():
    stubs = {"a": _Stub(["u"], {"y": {"u"}}), "b": _Stub(["u"], {"y": {"u"}})}
    coupling = _coupling(stubs, [("a", "y", "b", "u"), ("b", "y", "a", "u")])
    plan, broken = gauss_seidel_plan(coupling)
    assert broken == ["a"]
    assert plan == [Write("a"), Read("a", ("y",)), Write("b"), Read("b", ("y",))]


# --- a new coupling is a new class ----------------------------------------------------------

class CountingGaussSeidel(GaussSeidel):
    """Gauss-Seidel that counts its macro steps: a coupling plugged in by name."""
    name = "counting-gauss-seidel"
    steps = 0

    def step(self, t):
        CountingGaussSeidel.steps += 1
        return super().step(t)


def test_a_registered_algorithm_class_runs_through_the_master(system_ssp, monkeypatch):
    monkeypatch.setitem(ALGORITHMS, CountingGaussSeidel.name, CountingGaussSeidel)
    CountingGaussSeidel.steps = 0
    mine = run(RunConfig(system_ssp, stop_time=0.2, step_size=1e-3, algorithm=CountingGaussSeidel.name))
    theirs = run(RunConfig(system_ssp, stop_time=0.2, step_size=1e-3))
    assert CountingGaussSeidel.steps == 200 and mine.config["algorithm"] == CountingGaussSeidel.name
    assert np.array_equal(mine.data, theirs.data)


# --- the execution a step at a time, and algorithms that choose their steps ---------------------

class HalvingGaussSeidel(GaussSeidel):
    """Gauss-Seidel that takes half the run's step: more points than the grid announces."""
    name = "halving-gauss-seidel"

    def setup(self, start_time, stop_time, step_size):
        super().setup(start_time, stop_time, step_size / 2)


class AlternatingGaussSeidel(GaussSeidel):
    """Gauss-Seidel whose steps alternate between 2/3 and 4/3 of the run's step, and whose last
    step lands on the stop time: a variable-step algorithm, in the base class's terms."""
    name = "alternating-gauss-seidel"

    def setup(self, start_time, stop_time, step_size):
        super().setup(start_time, stop_time, step_size)
        self.nominal, self.taken = step_size, []

    def step(self, t):
        h = self.nominal * (2 / 3 if len(self.taken) % 2 == 0 else 4 / 3)
        self.step_size = min(h, self.stop_time - t)
        self.taken.append(super().step(t))
        return self.taken[-1]


def test_step_and_simulate_until_give_the_numbers_of_a_run(system_ssp, tmp_path):
    # libcosim's shape: initialize, a few single steps, simulate_until, the rest, finish.
    from cosim.engine.execution import Execution
    from cosim.engine.master import input_sources, load_slaves, prepare, time_grid
    from cosim.engine.recorders import MemoryRecorder
    from cosim.engine.algorithms import make_algorithm
    config = RunConfig(system_ssp, stop_time=0.2, step_size=1e-3)
    expected = run(config)
    system = ssp.read_ssp(system_ssp)
    prepared = prepare(config, system, tmp_path / "prepared")
    recorder = MemoryRecorder()
    execution = Execution(load_slaves(config, system, tmp_path / "slaves"), input_sources(prepared.system),
                          make_algorithm("gauss-seidel"), [recorder])
    execution.initialize(0.0, 0.2, 1e-3, prepared.values)
    assert [execution.step() for _ in range(3)] == [1e-3] * 3 and execution.time == 3e-3
    execution.simulate_until(0.1)
    assert execution.time == 100 * 1e-3 and execution.points == 101
    execution.simulate_until(0.2)
    outcome = execution.finish()
    assert outcome.status == "complete" and outcome.points == time_grid(system, config).n_steps + 1
    assert np.array_equal(recorder.time, expected.time) and np.array_equal(recorder.data, expected.data)


def test_an_algorithm_that_takes_more_steps_than_the_grid_is_recorded_whole(system_ssp, monkeypatch):
    # The recorder's table is made for the grid's points and grows; the run equals one at the
    # smaller step, bit for bit (the same calls to the FMUs at the same times).
    monkeypatch.setitem(ALGORITHMS, HalvingGaussSeidel.name, HalvingGaussSeidel)
    mine = run(RunConfig(system_ssp, stop_time=0.1, step_size=1e-3, algorithm=HalvingGaussSeidel.name))
    fine = run(RunConfig(system_ssp, stop_time=0.1, step_size=5e-4))
    assert mine.status == "complete" and mine.time.size == 201
    assert np.array_equal(mine.time, fine.time) and np.array_equal(mine.data, fine.data)


def test_a_variable_step_algorithm_is_one_class_and_the_time_is_the_exact_sum_of_its_steps(system_ssp, monkeypatch):
    from fractions import Fraction
    monkeypatch.setitem(ALGORITHMS, AlternatingGaussSeidel.name, AlternatingGaussSeidel)
    r = run(RunConfig(system_ssp, stop_time=0.1, step_size=1e-3, algorithm=AlternatingGaussSeidel.name))
    assert r.status == "complete", r.error
    steps = np.diff(r.time)
    assert np.allclose(steps[:-1:2], 2e-3 / 3) and np.allclose(steps[1:-1:2], 4e-3 / 3)
    # every communication point is the exact sum of the steps before it, rounded once
    taken = [2e-3 / 3 if i % 2 == 0 else 4e-3 / 3 for i in range(r.time.size - 2)]
    taken.append(0.1 - float(sum(Fraction(h) for h in taken)))
    exact = [float(sum((Fraction(h) for h in taken[:k]), Fraction(0))) for k in range(r.time.size)]
    assert r.time.tolist() == exact and r.time[-1] == 0.1


# --- observers and manipulators -------------------------------------------------------------

class _Collect(Observer):
    def start(self, info):
        self.info, self.times, self.rows, self.outcomes = info, [], [], []

    def observe(self, k, t, signals):
        self.times.append((k, t))
        self.rows.append(signals.copy())

    def finish(self, outcome):
        self.outcomes.append(outcome)


def test_an_observer_sees_every_point_with_the_recorded_values(system_ssp):
    collect = _Collect()
    r = run(RunConfig(system_ssp, stop_time=0.05, step_size=1e-3), observers=[collect])
    assert collect.times == [(k, k * 1e-3) for k in range(51)]
    assert list(collect.info.names) == r.names and collect.info.n_steps == 50
    assert np.array_equal(np.array(collect.rows), r.data)
    assert [o.status for o in collect.outcomes] == ["complete"]


def test_overriding_the_actuator_forces_with_zero_gives_the_passive_vehicle(system_ssp):
    # The manipulator replaces the controller's outputs before the plant gets them: the active
    # vehicle then moves exactly like the passive one (law 0, whose force is 0 by the law).
    zero = [SignalOverride(f"{CONTROLLER}.F_front", 0.0), SignalOverride(f"{CONTROLLER}.F_rear", 0.0)]
    track = {TRACK: {"spectrum": 2, "seed": 3}}
    forced = run(RunConfig(system_ssp, stop_time=0.5, overrides=track), manipulators=zero)
    passive = run(RunConfig(system_ssp, stop_time=0.5, overrides={**track, CONTROLLER: {"law": 0}}))
    active = run(RunConfig(system_ssp, stop_time=0.5, overrides=track))
    for name in ("plant.y_c", "plant.a_y_c", "plant.psi_c"):
        assert np.array_equal(forced.column(name), passive.column(name)), name
    assert np.abs(active.column("plant.y_c") - passive.column("plant.y_c")).max() > 0
    assert not forced.column("controller.F_front").any()


def test_an_override_of_an_unknown_output_is_refused_before_the_run(system_ssp):
    with pytest.raises(ValueError, match="override of 'controller.F_side': no such output"):
        run(RunConfig(system_ssp, stop_time=0.01), manipulators=[SignalOverride("controller.F_side", 0.0)])


# --- the reference runs any system the .ssd describes ---------------------------------------

def test_the_reference_runs_another_system_as_the_co_simulation_does(fmu_dir, system_ssp, tmp_path):
    # Track and plant only: the forces are unconnected and keep their start value 0, so the
    # plant moves as in the full system with the passive law.
    full = rail_vehicle_system(track_source="german_high", seed=2)
    track_plant = ssp.System("TrackPlant", [c for c in full.components if c.name != CONTROLLER],
                             [k for k in connections() if CONTROLLER not in (k.start_component, k.end_component)])
    path = ssp.write_ssp(track_plant, {SOURCES[c]: fmu_dir / SOURCES[c].split("/")[1] for c in (TRACK, PLANT)},
                         tmp_path / "TrackPlant.ssp")
    with pytest.warns(Warning, match="input plant.F_front is not connected: it keeps its start value 0.0 N"):
        cosim = run(RunConfig(path, stop_time=0.3, step_size=1e-3))
    with pytest.warns(Warning, match="input plant.F_rear is not connected"):
        reference = run_reference(RunConfig(path, stop_time=0.3, step_size=1e-3))
    assert reference.config["slaves"] == ["in-process"] and cosim.config["slaves"] == ["fmi"]
    assert cosim.names == reference.names and not any(n.startswith(CONTROLLER) for n in cosim.names)
    assert np.array_equal(cosim.data, reference.data)
    passive = run(RunConfig(system_ssp, stop_time=0.3, step_size=1e-3,
                            overrides={TRACK: {"spectrum": 2, "seed": 2}, CONTROLLER: {"law": 0}}))
    assert np.array_equal(cosim.column("plant.a_y_c"), passive.column("plant.a_y_c"))


def test_the_reference_refuses_an_fmu_it_has_no_model_of(system_ssp, tmp_path):
    # The controller FMU under another model identifier: same interface, but not one of ours.
    foreign = tmp_path / "Foreign.fmu"
    with zipfile.ZipFile(system_ssp.parent / "SkyhookController.fmu") as src, \
            zipfile.ZipFile(foreign, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelIdentifier="SkyhookController"', b'modelIdentifier="Foreign"')
            dst.writestr(item, data)
    with pytest.raises(ValueError, match="no adapter for an FMU called 'Foreign'"):
        run_reference(RunConfig(system_ssp, stop_time=0.01, replace={CONTROLLER: foreign}))


def test_a_model_refusal_reaches_the_reference_run_with_the_models_own_words(system_ssp):
    # Inside the declared range, refused by the model itself: a numerically singular mass matrix.
    r = run_reference(RunConfig(system_ssp, stop_time=0.01, overrides={PLANT: {"m_c": 1e-300}}))
    assert r.refused and r.status == "partial"
    assert "component 'plant': fmi2ExitInitializationMode" in r.error
    assert "the mass of y_c (1e-300 kg)" in r.error


# --- model descriptions, read once per FMU content -------------------------------------------

def test_a_model_description_is_read_once_per_file_content_and_again_when_the_file_changes(fmu_dir, tmp_path):
    from cosim.engine.interface import load_model_description
    original = fmu_dir / "SkyhookController.fmu"
    copy = tmp_path / "copy.fmu"
    copy.write_bytes(original.read_bytes())
    first = load_model_description(original, "controller")
    assert load_model_description(copy, "controller") is first    # the same content at another path
    # the file rewritten in place (another build at the same path): its own description
    guid = "{00000000-0000-0000-0000-000000000001}"
    edited = edited_copy(original, tmp_path / "edited.fmu",
                         lambda xml: re.sub(r'guid="[^"]*"', f'guid="{guid}"', xml, count=1))
    copy.write_bytes(edited.read_bytes())
    again = load_model_description(copy, "controller")
    assert again.guid == guid != first.guid
    assert load_model_description(original, "controller") is first
