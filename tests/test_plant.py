"""Physics of the 13-DOF plant library, checked against independent computations."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import plant
from plant import assembly
from plant.assembly import DOF_NAMES, N_DOF, assemble, suspension_elements
from plant.discrete import INPUT_HOLD, INPUT_TRACK_RAMP, ExactStepper, exact_step_matrices, rate_slope_matrix
from plant.statespace import FORCE_SLICE, N_INPUT, TRACK_DISPLACEMENT_SLICE, TRACK_RATE_SLICE

PRESETS = ("paper", "coach")


@pytest.mark.parametrize("name", PRESETS)
def test_suspension_and_vehicle_matrices_symmetric(name):
    p = plant.preset(name)
    K_s, C_s = assemble(suspension_elements(p))
    assert np.allclose(K_s, K_s.T, rtol=0, atol=1e-9 * np.abs(K_s).max())
    assert np.allclose(C_s, C_s.T, rtol=0, atol=1e-9 * np.abs(C_s).max())
    M, C, K, _ = plant.second_order_matrices(p)
    assert np.array_equal(K, K.T) and np.array_equal(C, C.T)
    # The suspension stores energy for any motion but a rigid lateral shift of the whole vehicle.
    assert np.linalg.eigvalsh(K_s).min() > -1e-6 * np.abs(K_s).max()
    assert np.linalg.eigvalsh(K).min() > 0


def test_secondary_lateral_spring_matches_the_paper_equation_1():
    """Equation (1), read term by term for the spring part of the front bogie: the generalized
    force on y_c is -k2y*(y_c + l psi_c - h1 theta_c - y_bf - h3 theta_bf)."""
    p = plant.preset("paper")
    K_s, _ = assemble([e for e in suspension_elements(p) if e.name == "secondary lateral spring f"])
    row = K_s[DOF_NAMES.index("y_c")]
    expected = np.zeros(N_DOF)
    for dof, coeff in (("y_c", 1), ("psi_c", p.l), ("theta_c", -p.h1), ("y_bf", -1), ("theta_bf", -p.h3)):
        expected[DOF_NAMES.index(dof)] = p.k2y * coeff
    assert np.allclose(row, expected)


@pytest.mark.parametrize("name", PRESETS)
def test_passive_vehicle_asymptotically_stable_at_300_kmh(name):
    p = plant.preset(name)
    assert math.isclose(p.V, 300 / 3.6)
    eig = np.linalg.eigvals(plant.state_space(p).A)
    assert eig.real.max() < 0


def test_eigenvalues_invariant_to_sign_conventions(monkeypatch):
    """Numbering the bogies and wheelsets from the other end (x axis reversed) is the same
    vehicle: the eigenvalues must not change."""
    p = plant.preset("coach")
    before = np.sort_complex(np.linalg.eigvals(plant.state_space(p).A))
    monkeypatch.setattr(assembly, "BOGIES", (("f", -1), ("r", +1)))
    monkeypatch.setattr(assembly, "WHEELSETS", tuple((j, b, -e) for j, b, e in assembly.WHEELSETS))
    import plant.statespace as ss_mod
    monkeypatch.setattr(ss_mod, "BOGIES", assembly.BOGIES)
    after = np.sort_complex(np.linalg.eigvals(plant.state_space(p).A))
    assert np.allclose(before, after, rtol=1e-9, atol=1e-9)


def test_zero_input_gives_zero_response():
    model = plant.VehicleModel(plant.preset("paper"))
    for _ in range(100):
        model.advance(1e-3)
        assert not model.outputs().any()


@pytest.mark.parametrize("name", PRESETS)
def test_static_track_offset_moves_whole_vehicle(name):
    """A static alignment offset seen equally by every wheelset shifts every lateral DOF by it,
    with no yaw or roll, at steady state: from the algebra and from a very long exact step."""
    p = plant.preset(name)
    ss = plant.state_space(p)
    offset = 0.004
    u = np.zeros(N_INPUT)
    u[TRACK_DISPLACEMENT_SLICE.start:TRACK_DISPLACEMENT_SLICE.start + 4] = offset
    x_static = -np.linalg.solve(ss.A, ss.B @ u)
    expected = np.array([offset if n.startswith("y") else 0.0 for n in DOF_NAMES])
    assert np.allclose(x_static[:N_DOF], expected, atol=1e-12)
    assert np.allclose(x_static[N_DOF:], 0.0, atol=1e-12)
    x = ExactStepper(ss.A, ss.B, INPUT_HOLD).step(np.zeros(2 * N_DOF), u, h=2000.0)
    assert np.allclose(x[:N_DOF], expected, atol=1e-9)


def test_static_cross_level_shifts_by_r0_theta():
    """A cross-level angle moves the axle by r0*theta (docs/conventions.md), and with it the vehicle."""
    p = plant.preset("coach")
    ss = plant.state_space(p)
    u = np.zeros(N_INPUT)
    u[TRACK_DISPLACEMENT_SLICE.start + 4:TRACK_DISPLACEMENT_SLICE.start + 8] = 0.002
    x_static = -np.linalg.solve(ss.A, ss.B @ u)
    assert np.allclose(x_static[DOF_NAMES.index("y_c")], p.r0 * 0.002, rtol=1e-9)


@pytest.mark.parametrize("name", PRESETS)
def test_exact_discretization_matches_solve_ivp(name):
    """A forced response (actuator forces and track inputs, piecewise linear in time) from
    the exact discretization with first-order hold, against a tight-tolerance ODE solver run
    from knot to knot: within an interval the input is linear and the solution smooth, so an
    explicit Runge-Kutta of order 8 meets its tolerance there in a few steps: 1e-12 in 10 000
    right-hand sides over the span (one Radau over the whole span, stepping over the input's
    kinks, took 150 000 for 5e-11)."""
    p = plant.preset(name)
    ss = plant.state_space(p)
    rng = np.random.default_rng(3)
    h = 2e-3
    knots = np.arange(0, 0.2 + h / 2, h)
    values = np.zeros((knots.size, N_INPUT))
    values[:, FORCE_SLICE] = 2000 * rng.standard_normal((knots.size, 2))
    values[:, TRACK_DISPLACEMENT_SLICE] = 1e-3 * np.cumsum(rng.standard_normal((knots.size, 8)), axis=0) * 0.1
    values[:, TRACK_RATE_SLICE] = 1e-2 * rng.standard_normal((knots.size, 8))

    stepper = ExactStepper(ss.A, ss.B, INPUT_HOLD)
    x = np.zeros(ss.A.shape[0])
    xs = [x]
    for k in range(knots.size - 1):
        slope = (values[k + 1] - values[k]) / h
        x = stepper.step(x, values[k], h, slope)
        xs.append(x)
    xs = np.array(xs)

    x = np.zeros(ss.A.shape[0])
    ys = [x]
    for k in range(knots.size - 1):
        t_k, Bu, Bslope = knots[k], ss.B @ values[k], ss.B @ ((values[k + 1] - values[k]) / h)
        sol = solve_ivp(lambda t, x: ss.A @ x + Bu + (t - t_k) * Bslope, (t_k, knots[k + 1]), x, method="DOP853",
                        rtol=1e-12, atol=1e-16)
        x = sol.y[:, -1]
        ys.append(x)
    ys = np.array(ys).T
    scale = np.abs(ys).max(axis=1, keepdims=True) + 1e-300
    assert np.max(np.abs(xs.T - ys) / scale) < 1e-6


def test_track_ramp_mode_equals_first_order_hold_with_the_rate_inputs():
    p = plant.preset("paper")
    ss = plant.state_space(p)
    rng = np.random.default_rng(1)
    u = rng.standard_normal(N_INPUT)
    x0 = rng.standard_normal(ss.A.shape[0]) * 1e-3
    h = 1e-3
    ramp = ExactStepper(ss.A, ss.B, INPUT_TRACK_RAMP)
    general = ExactStepper(ss.A, ss.B, INPUT_HOLD)
    slope = rate_slope_matrix() @ u
    assert np.allclose(ramp.step_fmu(np.concatenate([x0, u]), h), general.step(x0, u, h, slope), rtol=1e-12)
    # the slope of each displacement is its own rate input, nothing else ramps
    assert np.array_equal(slope[TRACK_DISPLACEMENT_SLICE], u[TRACK_RATE_SLICE])
    assert not slope[FORCE_SLICE].any() and not slope[TRACK_RATE_SLICE].any()


def test_step_matrices_cached_per_step_size(monkeypatch):
    p = plant.preset("paper")
    ss = plant.state_space(p)
    calls = []
    import plant.discrete as disc
    real = disc.exact_step_matrices
    monkeypatch.setattr(disc, "exact_step_matrices", lambda *a: calls.append(a[2]) or real(*a))
    stepper = ExactStepper(ss.A, ss.B)
    xu = np.zeros(ss.A.shape[0] + N_INPUT)
    for h in (1e-3, 1e-3, 5e-4, 1e-3, 5e-4, 2e-3):
        stepper.step_fmu(xu, h)
    assert calls == [1e-3, 5e-4, 2e-3]


def test_exact_step_of_a_single_oscillator():
    """The discretization against the closed-form response of m x'' + k x = F (held)."""
    m, k, F, h = 2.0, 50.0, 3.0, 0.37
    A = np.array([[0.0, 1.0], [-k / m, 0.0]])
    B = np.array([[0.0], [1.0 / m]])
    Phi, G0, G1 = exact_step_matrices(A, B, h)
    x = Phi @ np.zeros(2) + G0 @ np.array([F])
    w = math.sqrt(k / m)
    assert np.allclose(x, [F / k * (1 - math.cos(w * h)), F / k * w * math.sin(w * h)], rtol=1e-12)
    # a ramp F(t) = s t: x = s/k (t - sin(w t)/w)
    s = 4.0
    x = G1 @ np.array([s])
    assert np.allclose(x[0], s / k * (h - math.sin(w * h) / w), rtol=1e-10)


def test_outputs_named_and_feedthrough_only_in_accelerations():
    ss = plant.state_space(plant.preset("paper"))
    names = [s.name for s in ss.outputs]
    assert len(names) == len(set(names))
    feed = ss.direct_feedthrough()
    for i, name in enumerate(names):
        if name.startswith("a_"):
            continue
        assert not feed[i].any(), name
    # car body accelerations depend on the forces, not directly on the track
    i = names.index("a_y_c")
    assert feed[i, FORCE_SLICE].all() and not feed[i, TRACK_DISPLACEMENT_SLICE].any()
    # a bogie acceleration depends on its own actuator only
    i = names.index("a_y_bf")
    assert feed[i, 0] and not feed[i, 1]


def test_sensor_and_stroke_outputs():
    p = plant.preset("coach")
    model = plant.VehicleModel(p)
    q = np.random.default_rng(2).standard_normal(N_DOF)
    model.x[N_DOF:] = q   # velocities
    model.x[:N_DOF] = 2 * q
    y = dict(zip(model.output_names, model.outputs()))
    d = dict(zip(DOF_NAMES, q))
    v_body_front = d["y_c"] + p.l * d["psi_c"] - p.h2 * d["theta_c"]
    assert math.isclose(y["v_body_front"], v_body_front, rel_tol=1e-12)
    assert math.isclose(y["v_body_rear"], d["y_c"] - p.l * d["psi_c"] - p.h2 * d["theta_c"], rel_tol=1e-12)
    assert y["v_bogie_rear"] == d["y_br"]
    stroke_rate = v_body_front - d["y_bf"] - p.h5 * d["theta_bf"]
    assert math.isclose(y["v_stroke_front"], stroke_rate, rel_tol=1e-12)
    assert math.isclose(y["stroke_front"], 2 * stroke_rate, rel_tol=1e-12)


def test_actuator_force_sign():
    """A positive F pushes the car body towards -y and the bogie towards +y."""
    model = plant.VehicleModel(plant.preset("paper"))
    model.u[0] = 1000.0
    y = dict(zip(model.output_names, model.outputs()))
    assert y["a_y_c"] < 0 and y["a_y_bf"] > 0 and y["a_y_br"] == 0
    assert math.isclose(y["a_y_c"], -1000.0 / 32000.0, rel_tol=1e-12)


def test_modes_reproduce_eigenvalues_and_name_the_body_mode():
    p = plant.preset("coach")
    for mode in plant.modes(p):
        wn = 2 * math.pi * mode.frequency_hz
        if mode.oscillatory:
            lam = complex(-mode.damping_ratio * wn, wn * math.sqrt(1 - mode.damping_ratio**2))
            assert abs(lam - mode.eigenvalue) < 1e-8 * abs(lam)
    oscillatory = [m for m in plant.modes(p) if m.oscillatory]
    lowest_three = {m.dominant_dof for m in oscillatory[:3]}
    assert lowest_three == {"y_c", "psi_c", "theta_c"}
    # the car body's own modes are named by where their energy is: in the car body
    assert all(m.motion.startswith("car body") and m.body_shares["car body"] > 0.95 for m in oscillatory[:3])
    rows = [line for line in plant.modal_table(p).splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(oscillatory)
    assert plant.modal_table(p).endswith(f"and {len(plant.modes(p)) - len(oscillatory)} overdamped (real) modes.")


@pytest.mark.parametrize("field,value,text", [
    ("m_c", 0.0, "m_c = 0.0 is not allowed: must be finite and > 0"),
    ("I_cz", -5.0, "I_cz = -5.0 is not allowed"),
    ("k2y", -1.0, "k2y = -1.0 is not allowed: must be finite and > 0"),
    ("c2y", float("nan"), "c2y = nan is not allowed"),
    ("V", 0.0, "V = 0.0 is not allowed: must be finite and > 0 \\[m/s\\]"),
    ("V", -83.0, "V = -83.0 is not allowed"),
    ("h1", float("inf"), "h1 = inf is not allowed: must be finite"),
])
def test_bad_parameters_raise_naming_parameter_value_and_rule(field, value, text):
    with pytest.raises(ValueError, match=text):
        plant.preset("paper", **{field: value})


def test_unknown_preset_and_parameter():
    with pytest.raises(ValueError, match="preset = 'tram' is not allowed: must be one of \\['coach', 'high_speed', 'paper'\\]"):
        plant.preset("tram")
    with pytest.raises(ValueError, match="preset = 7 is not allowed"):
        plant.preset(7)
    with pytest.raises(ValueError, match="unknown vehicle parameter.*'mass'"):
        plant.preset("paper", mass=1.0)


def test_coach_preset_changes_only_the_documented_values():
    paper, coach = plant.preset("paper").as_dict(), plant.preset("coach").as_dict()
    changed = {k for k in paper if paper[k] != coach[k]}
    assert changed == {"W", "I_cz", "I_cx", "l", "l1"}
    assert coach["W"] == pytest.approx((32000 + 2 * 3296 + 4 * 1750) * 9.81 / 4, rel=2e-3)


# ---- the 17-DOF model, roll gravity and the cross-level's roll --------------------------

def test_13_dof_model_is_the_17_dof_model_with_wheelset_yaw_held_at_zero():
    """One element list for both models: the 13-DOF matrices are the 17-DOF ones with the
    wheelset yaw rows and columns struck out, and the 17-DOF model adds only what wheelset yaw
    brings (its inertia, the creep couplings, the primary yaw elements on psi_b - psi_w)."""
    for name in ("paper", "coach", "high_speed"):
        p13, p17 = plant.preset(name, dof=13), plant.preset(name, dof=17)
        for m13, m17 in zip(plant.second_order_matrices(p13), plant.second_order_matrices(p17)):
            assert np.array_equal(m13, m17[:13, :13] if m13.ndim == 2 and m13.shape[1] == 13 else m17[:13])
    p = plant.preset("paper", dof=17)
    M, C, K, _ = plant.second_order_matrices(p)
    names = plant.dof_names(17)
    i_y, i_psi, i_b = names.index("y_w1"), names.index("psi_w1"), names.index("psi_bf")
    assert M[i_psi, i_psi] == p.I_w
    assert K[i_y, i_psi] == -2 * p.f22                                  # + 2 f22 psi_w on the wheelset
    assert K[i_psi, i_y] == pytest.approx(2 * p.f11 * p.b * p.lambda_e / p.r0, rel=1e-15)
    assert C[i_psi, i_psi] == pytest.approx(2 * p.f11 * p.b**2 / p.V, rel=1e-15)
    assert K[i_psi, i_b] == -p.k1x * p.b1**2                            # primary yaw on psi_b - psi_w


def test_roll_gravity_is_the_hessian_of_the_potential_energy_of_gravity():
    """The -m g h terms against a finite-difference Hessian of the exact potential energy of the
    car body and bogies turning about their suspension levels (heights from cosines, not
    linearised)."""
    p = plant.preset("high_speed")
    g = 9.81

    def potential(th_c, th_bf, th_br):
        z_c = p.h1 * math.cos(th_c) + 0.5 * sum((p.h3 + p.h4) * math.cos(t) for t in (th_bf, th_br))
        return g * (p.m_c * z_c + p.m_b * p.h4 * (math.cos(th_bf) + math.cos(th_br)))

    d = 1e-4
    hessian = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            def V(di, dj):
                x = np.zeros(3)
                x[i] += di
                x[j] += dj
                return potential(*x)
            hessian[i, j] = (V(d, d) - V(d, -d) - V(-d, d) + V(-d, -d)) / (4 * d * d)
    K_on = plant.second_order_matrices(p)[2]
    K_off = plant.second_order_matrices(p.with_values(roll_gravity=0))[2]
    idx = [plant.dof_names(17).index(n) for n in ("theta_c", "theta_bf", "theta_br")]
    assert np.allclose((K_on - K_off)[np.ix_(idx, idx)], hessian, rtol=1e-6, atol=1e-3)
    others = np.ones_like(K_on, dtype=bool)
    others[np.ix_(idx, idx)] = False
    assert np.array_equal(K_on[others], K_off[others])
    # about 18 % of the car body's roll stiffness by its secondary roll springs, as the issue says
    assert p.m_c * g * p.h1 / (2 * p.k2z * p.b2**2) == pytest.approx(0.19, abs=0.01)


def test_static_cross_level_rolls_the_whole_vehicle_with_the_track():
    """With the wheelsets rolling with the cross-level, a static cross-level theta under every
    wheelset rolls every body by theta with no suspension strained, and the tilted rail plane's
    push W theta is carried by the gravitational stiffness: y_w - y_t = W theta / K_gy."""
    p = plant.preset("coach", cross_level_roll=1)
    ss = plant.state_space(p)
    theta = 0.002
    u = np.zeros(N_INPUT)
    u[TRACK_DISPLACEMENT_SLICE.start + 4:TRACK_DISPLACEMENT_SLICE.start + 8] = theta
    q = dict(zip(DOF_NAMES, -np.linalg.solve(ss.A, ss.B @ u)[:N_DOF]))
    y_w = theta * (p.r0 + p.W / p.K_gy)
    y_b = y_w + p.h4 * theta
    expected = {"theta_c": theta, "theta_bf": theta, "theta_br": theta, "psi_c": 0.0, "psi_bf": 0.0,
                "psi_br": 0.0, "y_bf": y_b, "y_br": y_b, "y_c": y_b + (p.h1 + p.h3) * theta,
                **{f"y_w{j}": y_w for j in range(1, 5)}}
    for name, value in expected.items():
        assert q[name] == pytest.approx(value, rel=1e-9, abs=1e-15), name


@pytest.mark.parametrize("name", ["paper", "coach", "high_speed"])
def test_17_dof_static_alignment_offset_moves_whole_vehicle(name):
    """Wheelset yaw does not change the statics of a uniform alignment offset: every lateral DOF
    moves by it, nothing yaws or rolls (creep forces vanish at rest, the yaw moment with y_w - y_t)."""
    p = plant.preset(name, dof=17)
    ss = plant.state_space(p)
    u = np.zeros(N_INPUT)
    u[TRACK_DISPLACEMENT_SLICE.start:TRACK_DISPLACEMENT_SLICE.start + 4] = 0.004
    x = -np.linalg.solve(ss.A, ss.B @ u)
    expected = np.array([0.004 if n.startswith("y") else 0.0 for n in plant.dof_names(17)])
    assert np.allclose(x[:17], expected, atol=1e-12) and np.allclose(x[17:], 0.0, atol=1e-12)


def test_maxwell_yaw_damper_against_its_frequency_response():
    """The yaw damper as a Maxwell element (c2x in series with k2x_series): the bogie's yaw
    moment on the car body per unit harmonic relative yaw is k_s c s / (k_s + c s), read from the
    state-space model's transfer function and from the closed form."""
    p = plant.preset("high_speed")
    el = [e for e in assembly.vehicle_elements(p) if e.name == "secondary yaw f"][0]
    assert el.maxwell and el.c == p.c2x * p.b3**2 and el.series_k == p.k2x_series * p.b3**2
    ss = plant.state_space(p)
    n = p.dof
    states = [s.name for s in ss.states]
    assert states[2 * n:] == ["x_damper_secondary_yaw_f", "x_damper_secondary_yaw_r"]
    # the damper's own equation: c dx/dt = k_s (d - x), so x/d = k_s / (k_s + c s)
    row = ss.A[2 * n]
    i_c, i_b = plant.dof_names(17).index("psi_c"), plant.dof_names(17).index("psi_bf")
    for f_hz in (0.5, 3.0, 20.0):
        s = 2j * math.pi * f_hz
        x_over_d = row[i_c] / (s - row[2 * n])          # d = psi_c - psi_bf, unit amplitude
        force = el.series_k * (1 - x_over_d)
        assert force == pytest.approx(el.series_k * el.c * s / (el.series_k + el.c * s), rel=1e-12)
    assert row[i_b] == -row[i_c]


def test_options_are_validated_with_a_clear_message():
    with pytest.raises(ValueError, match="vehicle option dof = 15 is not allowed: must be one of \\[13, 17\\]"):
        plant.preset("paper", dof=15)
    with pytest.raises(ValueError, match="vehicle option roll_gravity = 2 is not allowed"):
        plant.preset("paper", roll_gravity=2)
    with pytest.raises(ValueError, match="vehicle parameter k2x_series = -1.0 is not allowed"):
        plant.preset("paper", k2x_series=-1.0)
    assert plant.preset("paper", dof=17.0).dof == 17


def test_wheelset_yaw_outputs_are_zero_in_the_13_dof_model_and_the_yaw_states_in_the_17():
    ss13 = plant.state_space(plant.preset("paper"))
    rows = [i for i, s in enumerate(ss13.outputs) if "psi_w" in s.name]
    assert len(rows) == 8 and not ss13.C[rows].any() and not ss13.D[rows].any()
    ss17 = plant.state_space(plant.preset("paper", dof=17))
    model = plant.VehicleModel(plant.preset("paper", dof=17))
    model.x[:] = np.arange(model.x.size) + 1.0
    y = dict(zip(model.output_names, model.outputs()))
    names = plant.dof_names(17)
    assert y["psi_w3"] == names.index("psi_w3") + 1.0
    assert y["v_psi_w3"] == 17 + names.index("psi_w3") + 1.0
    assert ss17.n_dof == 17 and model.x.size == 34
