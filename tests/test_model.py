"""Plant model, eqs. (1)-(5), disturbance (49), RK4."""

import math

import numpy as np
import pytest

from heli_sim.model import CASE_UNCERTAINTY, Disturbance, TruePlant, f, nominal_terms, rk4_step
from heli_sim.presets import make_plant, plant_params

PAPER = plant_params("paper")


def test_eq1_eq2_known_answer_level_attitude():
    """x = 0, u = [1, 0] V on the paper preset.

    f1 = Jp + m Lcm^2 = 0.0232 + 1.07 * 0.0071^2 = 0.0232539387
    theta_dd = (Kpp * 1 - m g Lcm) / f1 = (0.0011 - 1.07 * 0.98 * 0.0071) / f1 = -0.27285958
    phi_dd = Kyp * 1 / (Jy + m Lcm^2) = -0.0027 / 0.0238539387 = -0.11318885
    """
    xdot = f(0.0, [0.0, 0.0, 0.0, 0.0], [1.0, 0.0], TruePlant(PAPER))
    assert xdot[0] == 0.0 and xdot[1] == 0.0
    assert xdot[2] == pytest.approx(-0.27285958, abs=1e-8)
    assert xdot[3] == pytest.approx(-0.11318885, abs=1e-8)


def test_eq1_eq2_known_answer_general_state():
    """theta = pi/6, phi = 0.1, theta_d = 0.2, phi_d = -0.3, u = [2, -1] V (eq. (3) by hand):

    f2 = -m g L cos(th) - Dp th_d - m L^2 sin cos phi_d^2 = -0.00786971315
    g1 = Jy + m L^2 cos^2 = 0.02384045403
    g2 = -Dy phi_d + 2 m L^2 phi_d th_d sin cos = 0.00659719726
    theta_dd = (f2 + 2 Kpp - Kpy) / f1 = -0.33842495
    phi_dd = (g2 + 2 Kyp - Kyy) / g1 = -0.04206307
    """
    x = [math.pi / 6, 0.1, 0.2, -0.3]
    xdot = f(0.0, x, [2.0, -1.0], TruePlant(PAPER))
    assert xdot[0] == 0.2 and xdot[1] == -0.3
    assert xdot[2] == pytest.approx(-0.33842495, abs=1e-8)
    assert xdot[3] == pytest.approx(-0.04206307, abs=1e-8)


def test_true_plant_adds_uncertainty_and_disturbance_eq4():
    x = np.array([0.1, -0.2, 0.3, 0.4])
    u = np.array([3.0, -2.0])
    L, B = nominal_terms(x, PAPER)
    t = 12.0
    plant = TruePlant(PAPER, uncertainty=-0.6, disturbance=Disturbance())
    expected = 0.4 * L + B @ u + 2.0 * np.array([math.sin(t), math.cos(t)])
    np.testing.assert_allclose(f(t, x, u, plant)[2:], expected, rtol=0, atol=1e-12)


def test_disturbance_eq49_off_until_10s():
    d = Disturbance()
    assert d(0.0) == (0.0, 0.0) and d(10.0) == (0.0, 0.0)
    assert d(10.5) == pytest.approx((2 * math.sin(10.5), 2 * math.cos(10.5)))


def test_cases_and_presets():
    assert CASE_UNCERTAINTY == {1: -0.1, 2: -0.6}
    assert make_plant("paper", 1).uncertainty == -0.1
    assert make_plant("paper", 2).disturbance.amplitude == 2.0
    aero2 = plant_params("aero2")
    # Quanser's identified torque constants: Dt * K (Quanser's Aero 2 model).
    assert aero2.kpp == pytest.approx(5.374e-4, rel=1e-3)
    assert aero2.kyp == pytest.approx(-5.341e-4, rel=1e-3)
    with pytest.raises(ValueError, match="preset"):
        make_plant("nope", 1)
    with pytest.raises(ValueError, match="case"):
        make_plant("paper", 3)


def test_aero2_preset_is_quanser_structure():
    """Jp th'' = -Dp th' - Ksp th + Kpp Vp + Kpy Vy (no gravity term)."""
    p = plant_params("aero2")
    x = [0.2, 0.0, 0.5, -0.1]
    xdot = f(0.0, x, [4.0, 1.0], TruePlant(p))
    assert xdot[2] == pytest.approx((-p.dp * 0.5 - p.ksp * 0.2 + p.kpp * 4 + p.kpy * 1) / p.jp)
    assert xdot[3] == pytest.approx((-p.dy * -0.1 + p.kyp * 4 + p.kyy * 1) / p.jy)


def test_rk4_is_fourth_order():
    plant = make_plant("paper", 2)
    x0 = np.array([0.1, -0.1, 0.5, 0.2])
    u = np.array([5.0, -3.0])

    def integrate(h, t_end=0.2):
        x = x0.copy()
        for k in range(int(round(t_end / h))):
            x = rk4_step(11.0 + k * h, x, u, h, plant)
        return x

    ref = integrate(0.0005)
    e1 = np.abs(integrate(0.02) - ref).max()
    e2 = np.abs(integrate(0.01) - ref).max()
    assert 12.0 < e1 / e2 < 20.0  # halving h divides the error by ~16


def _reference_accel(t, th, thd, phd, vp, vy, plant):
    """Eq. (3)-(4) written out again in plain Python: the oracle of the compiled plant (heli_sim.plant_kernel)."""
    p, d = plant.params, plant.disturbance
    c, s = math.cos(th), math.sin(th)
    ml2 = p.m * p.l_cm ** 2
    f1, g1 = p.jp + ml2, p.jy + ml2 * c * c
    f2 = -p.m * p.g * p.l_cm * c - p.dp * thd - p.ksp * th - ml2 * s * c * phd * phd
    g2 = -p.dy * phd + 2.0 * ml2 * phd * thd * s * c
    on = d.amplitude != 0.0 and d.onset < t <= d.end
    d0, d1 = (d.amplitude * math.sin(d.frequency * t), d.amplitude * math.cos(d.frequency * t)) if on else (0.0, 0.0)
    k = 1.0 + plant.uncertainty
    return (k * f2 + p.kpp * vp + p.kpy * vy) / f1 + d0, (k * g2 + p.kyp * vp + p.kyy * vy) / g1 + d1


@pytest.mark.parametrize("preset", ["paper", "aero2"])
def test_the_compiled_rk4_step_is_the_equations(preset):
    """rk4_step (heli_sim.plant_kernel.rk4, compiled) against RK4 over the oracle above: both presets, both cases,
    before, inside and after the disturbance's window, random states and inputs."""
    rng = np.random.default_rng(7)
    for case in (1, 2):
        plant = make_plant(preset, case, disturbance_onset=1.0, disturbance_end=2.0)
        for t in (0.5, 1.0, 1.5, 2.5):
            for _ in range(50):
                x, u, h = rng.normal(0, 0.5, 4), rng.normal(0, 10, 2), 0.002
                acc = lambda tt, y: np.array([y[2], y[3], *_reference_accel(tt, y[0], y[2], y[3], u[0], u[1], plant)])  # noqa: E731
                k1 = acc(t, x)
                k2 = acc(t + h / 2, x + h / 2 * k1)
                k3 = acc(t + h / 2, x + h / 2 * k2)
                k4 = acc(t + h, x + h * k3)
                want = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                assert np.allclose(rk4_step(t, x, u, h, plant), want, rtol=0, atol=1e-12), (case, t)
