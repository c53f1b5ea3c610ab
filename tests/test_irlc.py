"""IRLC: control law (37), critic (18)/(22)/(25), barrier guard, anti-windup, parameters, closed loop."""

import math

import numpy as np
import pytest

from heli_control.controllers import make_controller, make_params
from heli_control.experiment import Scenario, metrics, run
from heli_control.irlc import ControllerConfigError, IRLCController, IRLCParams
from heli_control.reference import Reference, SineReference
from heli_sim.model import nominal_terms
from heli_sim.presets import plant_params

PAPER = plant_params("paper")


def ref_at(xd=(0.0, 0.0), v=(0.0, 0.0), a=(0.0, 0.0)):
    return Reference(np.array(xd, float), np.array(v, float), np.array(a, float))


def test_eq37_known_answer_at_rest():
    """z1 = 0, z2 = [0.1, 0], fresh estimates (W_a = 0, zeta = 0, kappa = 1):
    L = [(-m g Lcm - Dp 0.1)/f1, 0] = [-0.35069586, 0];  xi = L + K2 z2 = [0.44930414, 0]
    gain = xi'xi / sqrt(xi'xi z2'z2 + 0.01^2) = 4.3857290;  u = -B^-1 (gain z2)."""
    c = IRLCController(IRLCParams(), PAPER)
    y = np.array([0.0, 0.0, 0.1, 0.0])
    u = c.update(0.0, 0.0, y, ref_at())
    _, B = nominal_terms(y, PAPER)
    expected = -np.linalg.solve(B, np.array([4.3857290 * 0.1, 0.0]))
    np.testing.assert_allclose(u, expected, rtol=1e-6)


def test_eq37_matches_vector_form_with_learned_weights():
    """The compiled step equals (37) written with numpy vectors, for random states and weights."""
    rng = np.random.default_rng(1)
    p = IRLCParams(voltage_limit=math.inf)
    c = IRLCController(p, PAPER)
    for _ in range(20):
        c.Wa = rng.normal(0, 0.1, c.Wa.shape)
        c.kappa, c.zeta = rng.uniform(0.2, 2.0), rng.uniform(0.0, 1.0)
        y = np.concatenate([rng.uniform(-0.25, 0.25, 2), rng.uniform(-0.5, 0.5, 2)])
        r = ref_at(rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.3, 0.3, 2))
        k1, k2, kc = np.array(p.k1), np.array(p.k2), np.array(p.kc)
        z1 = y[:2] - r.xd
        z2 = y[2:] - (-k1 * z1 + r.xd_dot)
        a1dot = -k1 * (y[2:] - r.xd_dot) + r.xd_ddot
        L, B = nominal_terms(y, PAPER)
        nu_a = np.exp(-np.sum((np.concatenate([y, a1dot]) - c.actor_centres) ** 2, axis=1))
        xi = L + c.Wa.T @ nu_a + np.tanh(z2 / p.b1) * c.zeta + kc**2 * z1 / (kc**2 - y[:2] ** 2) + k2 * z2
        num = z2 * c.kappa**2 * (xi @ xi)
        expected = -np.linalg.solve(B, num / math.sqrt(c.kappa**2 * (z2 @ z2) * (xi @ xi) + p.delta_bar**2))
        np.testing.assert_allclose(c.update(0.0, 0.0, y, r), expected, rtol=1e-9, atol=1e-12)


def _numpy_step(s: dict, p: IRLCParams, c: IRLCController, dt: float, y, r):
    """(37)-(41) with (16)/(18)/(22)/(25) written with numpy vectors (docs/algorithm.md), updating ``s``."""
    k1, k2, kc = np.array(p.k1), np.array(p.k2), np.array(p.kc)
    z1 = y[:2] - r.xd
    z2 = y[2:] - (-k1 * z1 + r.xd_dot)
    a1dot = -k1 * (y[2:] - r.xd_dot) + r.xd_ddot
    L, B = nominal_terms(y, PAPER)
    ratio = np.minimum(np.abs(y[:2]) / kc, p.barrier_ratio_max)
    beta = z1 / (1.0 - ratio**2) if p.barrier else z1
    nu_c = np.exp(-np.sum((np.concatenate([y[:2], z1]) - c.critic_centres) ** 2, axis=1) / p.width_c**2)
    nu_a = np.exp(-np.sum((np.concatenate([y, a1dot]) - c.actor_centres) ** 2, axis=1) / p.width_a**2)
    q = s["Wc"].T @ nu_c if p.use_critic else np.zeros(2)
    tz = np.tanh(z2 / p.b1)
    xi = L + s["Wa"].T @ nu_a + tz * s["zeta"] + beta + k2 * z2
    gain = s["kappa"] ** 2 * (xi @ xi) / math.sqrt(s["kappa"] ** 2 * (xi @ xi) * (z2 @ z2) + p.delta_bar**2)
    u = -np.linalg.solve(B, gain * z2)
    saturated = np.max(np.abs(u)) > p.voltage_limit
    if saturated:
        u = u * p.voltage_limit / np.max(np.abs(u))
    if dt > 0.0:
        if p.use_critic and s["prev"] is not None:
            gamma = p.discount ** (dt / p.integration_interval)
            scale = p.integration_interval * (gamma - 1.0) / math.log(p.discount)
            pe = scale * ((np.abs(z1) > p.cost_threshold) if p.cost == "threshold" else (z1 / p.cost_threshold) ** 2)
            dnu = gamma * nu_c - s["prev"] if p.critic_form == "standard" else nu_c - gamma * s["prev"]
            e_c = s["Wc"].T @ dnu + pe
            s["Wc"] = s["Wc"] + dt * p.lambda_c * (-np.outer(dnu, e_c) - p.sigma_c * s["Wc"])
        dk = p.lambda_1 * (z2 @ xi - p.sigma_1 * s["kappa"])
        dz = p.lambda_2 * (z2 @ tz - p.sigma_2 * s["zeta"])
        dWa = p.lambda_a * (np.outer(nu_a, z2 + q) - p.sigma_a * s["Wa"])
        if saturated and p.anti_windup:
            dWa = np.where(dWa * s["Wa"] < 0.0, dWa, 0.0)
            dk = dk if dk * s["kappa"] < 0.0 else 0.0
            dz = dz if dz * s["zeta"] < 0.0 else 0.0
        s["Wa"] = s["Wa"] + dt * dWa
        s["kappa"] += dt * dk
        s["zeta"] += dt * dz
    s["prev"] = nu_c
    return u


@pytest.mark.parametrize("overrides", [
    {}, {"voltage_limit": 2.0}, {"voltage_limit": 2.0, "anti_windup": False}, {"critic_form": "printed"},
    {"cost": "quadratic", "barrier": False}, {"use_critic": False}, {"width_c": 0.3, "width_a": 2.0},
])
def test_compiled_step_equals_the_numpy_equations_while_learning(overrides):
    """400 learning steps over random states and step lengths: u, W_c, W_a, kappa_hat, zeta_hat and the
    critic's Q_hat equal the numpy form of the equations (the first step, dt = 0, learns nothing)."""
    rng = np.random.default_rng(7)
    p = IRLCParams(lambda_c=50.0, **overrides)
    c = IRLCController(p, PAPER)
    c.Wc[:] = rng.normal(0.0, 0.01, c.Wc.shape)  # learned weights, so that anti-windup has something to shrink
    c.Wa[:] = rng.normal(0.0, 0.01, c.Wa.shape)
    s = {"Wc": c.Wc.copy(), "Wa": c.Wa.copy(), "kappa": p.kappa_0, "zeta": p.zeta_0, "prev": None}
    start = (c.Wc.copy(), c.Wa.copy())
    y = np.zeros(4)
    for k in range(400):
        y = np.clip(y + rng.normal(0.0, 0.02, 4), [-0.35, -0.27, -1.0, -1.0], [0.35, 0.27, 1.0, 1.0])
        r = ref_at(rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.3, 0.3, 2))
        dt = rng.uniform(0.001, 0.003) if k else 0.0
        expected = _numpy_step(s, p, c, dt, y, r)
        np.testing.assert_allclose(c.update(0.0, dt, y, r), expected, rtol=1e-9, atol=1e-12)
    assert not np.allclose(s["Wa"], start[1]) and (not p.use_critic or not np.allclose(s["Wc"], start[0]))  # it learned
    np.testing.assert_allclose(c.Wa, s["Wa"], rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(c.Wc, s["Wc"], rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose((c.kappa, c.zeta), (s["kappa"], s["zeta"]), rtol=1e-9)
    i = c.internals()
    np.testing.assert_allclose(i[10:12], (np.linalg.norm(s["Wa"]), np.linalg.norm(s["Wc"])), rtol=1e-9)


@pytest.mark.parametrize("form, sign", [("standard", 1.0), ("printed", -1.0)])
def test_critic_fixed_point_eq18_eq22(form, sign):
    """Constant X_c and cost 1 on both axes: e_c -> 0 gives Q_hat = +-p_e / (1 - varsigma),
    p_e = T (varsigma - 1) / ln(varsigma) (18).  The printed (22) converges to the negative value."""
    p = IRLCParams(sigma_c=0.0, lambda_c=200.0, critic_form=form, discount=0.9)
    c = IRLCController(p, PAPER)
    y = np.array([0.05, 0.05, 0.0, 0.0])  # z1 = 0.05 > e on both axes
    for k in range(3000):
        c.update(k * 0.002, 0.002 if k else 0.0, y, ref_at())
    p_e = 0.002 * (0.9 - 1.0) / math.log(0.9)
    q_hat = c.internals()[6:8]
    np.testing.assert_allclose(q_hat, sign * p_e / (1 - 0.9), rtol=1e-3)


def test_threshold_cost_eq16_is_silent_inside_e():
    c = IRLCController(IRLCParams(), PAPER)
    y = np.array([0.003, -0.003, 0.0, 0.0])  # |z1| < e = 0.004
    for k in range(500):
        c.update(k * 0.002, 0.002 if k else 0.0, y, ref_at())
    assert np.all(c.Wc == 0.0)


def test_barrier_guard_never_inf_or_nan():
    """|x1| >= Kc must saturate the barrier term and raise the flag, not produce inf/NaN (docs/algorithm.md, IBLF)."""
    c = IRLCController(IRLCParams(), PAPER)
    for th in (0.368, 0.5, -1.0):
        u = c.update(0.0, 0.002, np.array([th, 0.281, 0.0, 0.0]), ref_at())
        assert np.all(np.isfinite(u))
        assert c.internals()[13] == 1.0
        assert np.max(np.abs(u)) <= 24.0


def test_input_limit_and_anti_windup():
    """Always saturated (1 V limit): with anti-windup no estimate grows; without it kappa winds up."""
    sc = Scenario(case=2, duration=4.0, voltage_limit=1.0)
    on = run("irlc", sc)
    off = run("irlc", sc, anti_windup=False)
    labels = on.labels
    sat = on.internals[:, labels.index("saturated")]
    assert sat[1:].mean() > 0.95
    assert np.max(np.abs(on.u)) <= 1.0 + 1e-12 and np.max(np.abs(on.h)) <= 1.0
    kappa_on = on.internals[:, labels.index("kappa_hat")]
    kappa_off = off.internals[:, labels.index("kappa_hat")]
    assert kappa_on.max() <= 1.0 + 1e-12
    assert kappa_off.max() > 1.5
    assert on.internals[:, labels.index("actor_weight_norm")].max() < off.internals[:,
                                                                                    labels.index("actor_weight_norm")].max()


@pytest.mark.parametrize("name, value", [
    ("k1", (0.0, 10.0)), ("k2", (8.0, -1.0)), ("kc", (0.368,)), ("discount", 1.0), ("discount", 0.0),
    ("lambda_c", -1.0), ("delta_bar", 0.0), ("voltage_limit", 0.0), ("voltage_limit", math.nan),
    ("cost", "linear"), ("critic_form", "other"), ("barrier_ratio_max", 1.0), ("b1", 0.0),
])
def test_bad_parameters_refused_with_name(name, value):
    with pytest.raises(ControllerConfigError, match=name):
        IRLCParams(**{name: value}).validate()


def test_network_shape_read_only_after_start():
    c = IRLCController(IRLCParams(), PAPER)
    assert len(c.critic_centres) == 64 and len(c.actor_centres) == 256  # n_c, n_a of Section IV
    c.set_params(IRLCParams(k1=(12.0, 12.0)))
    assert c.params.k1 == (12.0, 12.0)
    with pytest.raises(ControllerConfigError, match="actor_counts"):
        c.set_params(IRLCParams(actor_counts=(2, 2, 2, 2, 2, 2)))


def test_unknown_controller_or_parameter_refused():
    with pytest.raises(ControllerConfigError, match="controller must be one of"):
        make_params("lqr")
    with pytest.raises(ControllerConfigError, match="unknown parameter"):
        make_params("irlc", gain=1.0)


def test_baselines_are_the_documented_variants():
    assert make_params("annc").use_critic is False
    rlc = make_params("rlc")
    assert rlc.cost == "quadratic" and rlc.barrier is False


@pytest.mark.parametrize("ramp", [0.0, 2.0])
def test_reference_derivatives(ramp):
    r = SineReference(ramp=ramp)
    h = 1e-5
    assert ramp == 0.0 or np.all(r(0.0).xd_dot == 0.0)
    for t in (0.3, 1.2, 2.0 + 1e-4, 11.0):
        np.testing.assert_allclose(r(t).xd_dot, (r(t + h).xd - r(t - h).xd) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(r(t).xd_ddot, (r(t + h).xd_dot - r(t - h).xd_dot) / (2 * h), atol=1e-8)


def test_closed_loop_case1_converges_within_constraints_and_limit():
    """Section IV case 1 with the 24 V limit: |x1i| < Kci at every step, |u|, |H(u)| <= 24 V,
    RMS |z1| over [10, 30] s below 0.01 rad on both axes."""
    m = metrics(run("irlc", Scenario(case=1, voltage_limit=24.0)))
    assert m["finite"] and m["constraint_held"]
    assert m["max_abs_u"] <= 24.0 + 1e-9 and m["max_abs_h"] <= 24.0
    assert m["rms_z1_pitch_10_30"] < 0.01 and m["rms_z1_yaw_10_30"] < 0.01


def test_pd_backstepping_exact_on_nominal_plant():
    """With dL = 0, d = 0 and no quantizer the backstepping law makes z1 decay to ~0."""
    from heli_sim.model import TruePlant, rk4_step

    ctrl = make_controller("pd", PAPER, voltage_limit=math.inf)
    plant = TruePlant(PAPER)
    ref = SineReference()
    x = np.zeros(4)
    for k in range(2500):
        u = ctrl.update(k * 0.002, 0.002, x, ref(k * 0.002))
        x = rk4_step(k * 0.002, x, u, 0.002, plant)
    assert np.max(np.abs(x[:2] - ref(2500 * 0.002).xd)) < 1e-4


def test_a_non_finite_step_gives_0_volts_and_keeps_the_learned_state():
    """Whatever reaches the core (here NaN and 1e300 measurements, which the node rejects before), the
    command is finite (0 V: the plant's safe input), the weights and estimates stay as they were, and
    the step is counted; the next good step runs on from the same state."""
    import numpy as np

    from heli_control.controllers import make_controller
    from heli_control.reference import SineReference
    from heli_sim.presets import plant_params

    ctrl = make_controller("irlc", plant_params("paper"))
    ref = SineReference()
    y = np.array([0.02, -0.01, 0.1, 0.0])
    for k in range(50):
        ctrl.update(k * 0.002, 0.002 if k else 0.0, y, ref(k * 0.002))
    saved = (ctrl.Wc.copy(), ctrl.Wa.copy(), ctrl.kappa, ctrl.zeta)
    for bad in (np.array([np.nan, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1e300, -1e300])):
        u = ctrl.update(0.1, 0.002, bad, ref(0.1))
        assert u.tolist() == [0.0, 0.0]
        assert np.array_equal(ctrl.Wc, saved[0]) and np.array_equal(ctrl.Wa, saved[1])
        assert (ctrl.kappa, ctrl.zeta) == saved[2:]
    assert ctrl.nonfinite == 2
    u = ctrl.update(0.102, 0.002, y, ref(0.102))
    assert np.all(np.isfinite(u)) and ctrl.nonfinite == 2
