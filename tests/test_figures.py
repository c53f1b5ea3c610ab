"""The comparison figures a person reads (issue 34): the run of interest on top, scales that show it, the
events marked, the quantizer's hysteresis visible, every figure the same size."""

import numpy as np
import pytest

from heli_control import figures
from heli_control.experiment import Scenario, run


@pytest.fixture(scope="module")
def runs():
    return [run("irlc", Scenario(case=1, duration=3.0)), run("pd", Scenario(case=1, duration=2.0))]


def test_every_figure_is_the_same_size_and_irlc_is_drawn_last(runs, tmp_path):
    import matplotlib.image

    paths = figures.write_figures(runs, tmp_path, title="t", events=[(1.0, "disturbance onset")], window=(1.0, 2.0))
    sizes = {matplotlib.image.imread(p).shape[:2] for p in paths}
    assert sizes == {(770, 1210)}, sizes  # FIGSIZE at DPI: tracking, inputs and errors alike
    order = [label for _j, _tr, label, _s in figures._drawn(runs[::-1], ["PD", "IRLC"])]
    assert order == ["PD", "IRLC"]  # the run of interest last, on top, whatever the order given
    styles = {label: s for _j, _tr, label, s in figures._drawn(runs, ["IRLC", "PD"])}
    assert styles["IRLC"]["zorder"] > styles["PD"]["zorder"] and styles["IRLC"]["lw"] > styles["PD"]["lw"]


def test_x_d_is_the_longest_run_s_and_a_different_one_is_drawn_too(runs):
    refs = figures._references(runs, ["IRLC", "PD"])
    assert len(refs) == 1 and refs[0][0][-1] == pytest.approx(3.0)  # not cut at the shorter run's 2 s
    other = run("pd", Scenario(case=1, duration=2.0, reference=runs[0].scenario.ref().__class__(frequency=2.0)))
    assert [lab for _t, _x, lab in figures._references([runs[0], other], ["IRLC", "PD"])] == ["$x_d$", "$x_d$ (PD)"]


def test_the_inputs_zoom_is_where_h_steps_while_u_moves_little(runs):
    tr = runs[0]
    a, b = figures._zoom_window(tr)
    w = (tr.t >= a) & (tr.t <= b)
    assert b - a == pytest.approx(figures.ZOOM_S) and a >= 1.0
    assert np.ptp(tr.u[w, 0]) < figures.ZOOM_SPAN_V and np.count_nonzero(np.diff(tr.h[w, 0])) >= 3


def test_the_errors_zoom_names_the_runs_beyond_its_scale(runs):
    tr = runs[0]
    w = (tr.t >= 1.0) & (tr.t <= 2.0)
    scale = figures.ZOOM_P95 * np.percentile(np.abs(tr.x[w, 0] - tr.xd[w, 0]), 95)
    assert not figures._leaves(tr, 0, 1.0, 2.0, scale)  # its own transient is under 5 % of the window
    assert figures._leaves(tr, 0, 1.0, 2.0, scale / 100)


def test_the_sweep_margin_scale_is_centred_and_reaches_the_worst_margin():
    rms = np.array([[1e-3, 2e-3]])
    grids = {"irlc": (rms, np.array([[0.02, -0.01]])), "pd": (rms * 10, np.array([[0.01, -12.0]]))}
    norm = figures._margin_norm(grids)
    assert norm(-12.0) == pytest.approx(0.0) and norm(0.02) == pytest.approx(1.0)  # to the worst either side
    assert norm(-0.001) <= 0.38 < 0.55 < norm(0.001)  # broken or held, never the pale middle of the map
    assert norm(-12.0) < norm(-0.1) < norm(-0.01) and norm(0.005) < norm(0.01)
    log = figures._rms_norm(grids)  # one RMS scale for every panel
    assert (log.vmin, log.vmax) == (pytest.approx(1e-3), pytest.approx(2e-2))
