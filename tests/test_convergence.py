"""The convergence rules of cosim.study.drivers.convergence against independent computations: the
figures against the paper's formulas, the changes by their definition, the chosen step against the
largest candidate that meets the rule in separately run pairs."""
import math

import numpy as np
import pytest

from cosim.engine.master import run
from cosim.study.drivers import convergence as cv
from cosim.study.model.config import DEFAULT_ALGORITHM, STUDY_STEP_S, StudyConfig
from cosim.study.model.system import write_system_ssp

STOP_S = 2.0


@pytest.fixture(scope="module")
def system_ssp(native_fmu_dir):
    # the native FMUs, as the study runs them: the rules are arithmetic on the runs' figures, and
    # the native FMUs give the pythonfmu ones' numbers bit for bit (tests/native_c/test_equality.py)
    return write_system_ssp(native_fmu_dir)


def _pair(system_ssp, step, algorithm="gauss-seidel", scenario="paper_bounded", active=None):
    study = StudyConfig(system_ssp, scenarios=(scenario,), stop_time=STOP_S, step_size=step, algorithm=algorithm,
                        active=active)
    return [run(study.run_config(scenario, passive)) for passive in (True, False)]


def test_figures_are_the_papers_formulas_on_the_recorded_samples(system_ssp):
    """The study's one evaluation (figures_of is cosim.study.evaluation.figures) against the
    paper's formulas computed here with numpy: peak-to-peak max - min, RMS about zero, the
    improvement (passive - active)/passive; the peak force max |F| over both bogies; Sperling's
    Wz of the car body's lateral acceleration (the comfort library, tested against the standard)."""
    from cosim.study.evaluation.comfort import sperling_wz_lateral
    passive, active = _pair(system_ssp, 1e-3)
    columns = [{n: r.column(n) for n in cv.RECORDED} for r in (passive, active)]
    figures = cv.figures_of(*columns, 1e3)
    for name in ("plant.y_c", "plant.psi_c", "plant.theta_c", "plant.a_y_c", "plant.a_psi_c", "plant.a_theta_c"):
        x_p, x_a = passive.column(name), active.column(name)
        for stat, value in (("ptp", lambda x: x.max() - x.min()), ("rms", lambda x: np.sqrt(np.mean(x ** 2)))):
            expected = 100.0 * (value(x_p) - value(x_a)) / value(x_p)
            assert figures[f"{name.split('.')[1]}.{stat}"] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert figures["peak_force_n"] == max(np.abs(active.column(f"controller.F_{b}")).max() for b in ("front", "rear"))
    assert figures["wz_passive"] == sperling_wz_lateral(passive.column("plant.a_y_c"), 1e3)
    assert figures["wz_active"] == sperling_wz_lateral(active.column("plant.a_y_c"), 1e3)
    assert set(figures) == set(cv.FIGURE_IDS) and len(cv.IMPROVEMENT_IDS) == 12


def test_changes_are_points_for_improvements_and_percent_for_values():
    a = {k: 50.0 for k in cv.IMPROVEMENT_IDS} | {"peak_force_n": 1010.0, "wz_passive": 2.0, "wz_active": 1.5}
    b = {k: 49.3 for k in cv.IMPROVEMENT_IDS} | {"peak_force_n": 1000.0, "wz_passive": 2.0, "wz_active": 1.53}
    c = cv.changes(a, b)
    assert all(c[k] == pytest.approx(0.7) for k in cv.IMPROVEMENT_IDS)
    assert c["peak_force_n"] == pytest.approx(1.0) and c["wz_passive"] == 0.0
    assert c["wz_active"] == pytest.approx(100 * 0.03 / 1.53)


def test_the_chosen_step_is_the_largest_meeting_the_rule_in_independent_runs(system_ssp):
    """gauss-seidel (held inputs) on paper_bounded for 2 s with a skyhook of 1e5 N s/m per bogie:
    the figures at 2, 1, 0.5, 0.25 ms from pairs run here, and the step the rule picks with a
    tolerance between the changes."""
    steps = (2e-3, 1e-3, 5e-4, 2.5e-4)
    figures = {}
    for h in steps:
        passive, active = _pair(system_ssp, h, active=cv.SKYHOOK_1E5)
        figures[h] = cv.figures_of({n: passive.column(n) for n in cv.RECORDED},
                                   {n: active.column(n) for n in cv.RECORDED}, 1 / h)
    largest = {h: max(cv.changes(figures[h], figures[h / 2]).values()) for h in steps[:-1]}
    assert largest[2e-3] > largest[1e-3] > largest[5e-4] > 0    # first order: halving halves the change
    tolerance = math.sqrt(largest[1e-3] * largest[5e-4])        # met at 0.5 ms, not at 1 ms
    cases = [cv.Case("paper_bounded", "paper_bounded", active=cv.SKYHOOK_1E5)]
    choice = cv.converged_step(cases, system_ssp, algorithm="gauss-seidel", candidates=steps[:-1],
                               tolerance_pp=tolerance, stop_time=STOP_S, workers=0)
    assert choice.step_s == 5e-4
    for h in steps:
        assert choice.table[("paper_bounded", h)].figures == pytest.approx(figures[h], rel=1e-12, abs=1e-12)
    none = cv.converged_step(cases, system_ssp, algorithm="gauss-seidel", candidates=(2e-3,), tolerance_pp=0.0,
                             stop_time=STOP_S, workers=0)
    assert none.step_s is None


def test_figures_with_error_are_the_pair_at_h_and_at_half_h(system_ssp):
    study = StudyConfig(system_ssp, scenarios=("german_high",), stop_time=STOP_S)
    assert study.macro_step_s == STUDY_STEP_S[DEFAULT_ALGORITHM] and study.algorithm == DEFAULT_ALGORITHM
    result = cv.figures_with_error(study, "german_high")
    h = result["step_s"]
    for step, key in ((h, "at_step"), (h / 2, "at_half_step")):
        passive, active = _pair(system_ssp, step, DEFAULT_ALGORITHM, "german_high")
        expected = cv.figures_of({n: passive.column(n) for n in cv.RECORDED},
                                 {n: active.column(n) for n in cv.RECORDED}, 1 / step)
        assert result[key] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert result["error"] == cv.changes(result["at_step"], result["at_half_step"])


def test_a_diverged_pair_has_no_figures(system_ssp):
    # the ramp's extrapolation with a skyhook of 7.5e5 N s/m per bogie is unstable at 2 ms (the
    # car body's yaw loop, 2 C l^2 / I_cz = 1116 1/s with the paper preset)
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=STOP_S, step_size=2e-3,
                        active={"controller": {"C_front": 1.5e6, "C_rear": 1.5e6, "alpha": 0.5}})
    result = cv.pair_figures(study, "paper_bounded")
    assert not result.ok and result.error
    with pytest.raises(ValueError, match="paper_bounded at step 0.002 s"):
        cv.figures_with_error(study, "paper_bounded")
