"""Metrics on synthetic signals with known answers."""

import math

import numpy as np
import pytest

from vffasa import metrics

T = np.arange(0.0, 4.0, 0.0005)


def test_recovery_time_of_an_exponential():
    err = 0.05 * np.exp(-5.0 * T)
    # |e| = 0.05 e^{-5 t} = 1 mm at t = ln(50) / 5.
    assert metrics.recovery_time(T, err, 0.001, 0.0) == pytest.approx(math.log(50) / 5, abs=1e-3)
    assert metrics.recovery_time(T, err * 0.0, 0.001, 1.0) == 0.0


def test_rise_time_never_reached_is_none_and_settling_reports_own_final():
    y = 0.167 * (1.0 - np.exp(-8.0 * T))  # MF-PD-like sag: settles at 167 mm, never at 200 mm
    assert metrics.rise_time(T, y, 0.2, 0.001) is None
    st, final = metrics.settling_time(T, y, 0.001, end=4.0)
    assert final == pytest.approx(0.167, abs=1e-6)
    assert st == pytest.approx(math.log(167) / 8.0, abs=2e-3)


def test_rise_time_of_a_second_order_step():
    a, b = 15.42, 32.13  # two real poles, e(0) = -0.2, de(0) = 0
    e = -0.2 * (b * np.exp(-a * T) - a * np.exp(-b * T)) / (b - a)
    y = 0.2 + e
    expected = T[np.nonzero(np.abs(e) > 0.001)[0][-1] + 1]
    assert metrics.rise_time(T, y, 0.2, 0.001) == pytest.approx(expected)
    assert 0.35 < expected < 0.45  # the paper's 0.436 s is of this order


def test_peak_deviation_and_window():
    err = np.where((T > 1.0) & (T < 1.5), np.sin(math.pi * (T - 1.0) / 0.5) * 0.054, 0.0)
    peak, when = metrics.peak_deviation(T, err, 1.0, 2.0)
    assert peak == pytest.approx(0.054, rel=1e-6)
    assert when == pytest.approx(1.25, abs=1e-3)
    assert math.isnan(metrics.peak_deviation(T, err, 5.0, 6.0)[0])  # empty window


def test_rmse_of_a_sine():
    sel = (T >= 2.0) & (T < 4.0)
    err = np.column_stack([0.02 * np.sin(2 * math.pi * 0.5 * T), np.full_like(T, 0.003)])
    np.testing.assert_allclose(metrics.rmse(err, sel), [0.02 / math.sqrt(2), 0.003], rtol=1e-3)


def test_step_time_stats():
    s = np.r_[np.full(10, 1.0), np.full(98, 50e-6), 2e-3, 5e-3, np.nan]
    st = metrics.step_time_stats(s, warmup=10)
    assert st["count"] == 100
    assert st["median_us"] == pytest.approx(50.0)
    assert st["max_us"] == pytest.approx(5000.0)
    assert st["within_4ms_pct"] == pytest.approx(99.0)
    assert st["within_1ms_pct"] == pytest.approx(98.0)


def test_fault_reduction():
    red = metrics.fault_reduction(
        {"fault": {"rf_fz_mean_n": 2.45, "tau_f1_peak_nm": 4.6}},
        {"fault": {"rf_fz_mean_n": 175.0, "tau_f1_peak_nm": 12.1}},
    )
    assert red["rf_fz_reduction_pct"] == pytest.approx(98.6, abs=0.05)
    assert red["tau_f1_peak_reduction_pct"] == pytest.approx(62.0, abs=0.05)


def _fault_run(fz_rf: np.ndarray, tau_f1: np.ndarray, ramp: bool):
    """A synthetic fault-scenario log: only the arrays the fault metrics read."""
    from vffasa.sim.log import Run

    n = T.size
    forces = np.zeros((n, 4, 3))
    forces[:, 0, 2] = fz_rf
    components = [{"type": "BaseShift", "start": 2.0, "ramp": 0.5, "offset": [-0.04, 0.04, 0]}]
    if ramp:
        components.append({"type": "WeightRamp", "target": "rf", "value": 100.0, "start": 2.0})
        components[-1]["ramp"] = 0.5
    names = ["roll", "pitch", "yaw", "px", "py", "pz", "q_f1", "q_h1"]
    arrays = {
        "t": T,
        "x": np.zeros((n, 8)),
        "x_ref": np.zeros((n, 8)),
        "forces": forces,
        "torques": np.column_stack([tau_f1, np.zeros(n)]),
        "step_time": np.full(n, 1e-4),
    }
    meta = {
        "state_names": names,
        "foot_names": ["rf", "lf", "rh", "lh"],
        "scenario": {"phases": {"fault": [2.0, 4.0]}, "components": components},
    }
    return Run(arrays, meta)


def test_fault_metrics_under_both_definitions():
    # W = I: a stand-up transient of 175 N at 0.1 s, 40 N standing; τ_f1 peaks 12.1 N m at 0.2 s.
    fz_nom = 40.0 + 135.0 * np.exp(-(((T - 0.1) / 0.02) ** 2))
    tau_nom = 3.0 + 9.1 * np.exp(-(((T - 0.2) / 0.02) ** 2))
    # Weighted: the same until the ramp, then 2.45 N (steady) with a 4-N bump at 3.0 s.
    after = T >= 2.5
    fz_w = np.where(after, 2.45 + 1.55 * np.exp(-(((T - 3.0) / 0.02) ** 2)), fz_nom)
    tau_w = np.where(after, 1.0 + 3.6 * np.exp(-(((T - 3.0) / 0.02) ** 2)), tau_nom)
    nominal = metrics.run_metrics(_fault_run(fz_nom, tau_nom, ramp=False))
    weighted = metrics.run_metrics(_fault_run(fz_w, tau_w, ramp=True))
    assert weighted["fault"]["weighted_window_s"] == [2.5, 4.0]
    red = metrics.fault_reduction(weighted, nominal)
    # Ours: steady means over 3.5–4 s (40 → 2.45 N) and peaks over 2–4 s (3.0 → 4.6 N m).
    assert red["rf_fz_nominal_n"] == pytest.approx(40.0, rel=1e-6)
    assert red["rf_fz_weighted_n"] == pytest.approx(2.45, rel=1e-6)
    assert red["tau_f1_peak_nominal_nm"] == pytest.approx(3.0, rel=1e-6)
    assert red["tau_f1_peak_weighted_nm"] == pytest.approx(4.6, rel=1e-4)
    # The paper's reading: W = I peak over the whole run, weighted peak after the ramp.
    assert red["rf_fz_peak_nominal_n"] == pytest.approx(175.0, rel=1e-4)
    assert red["rf_fz_peak_nominal_t_s"] == pytest.approx(0.1, abs=1e-3)
    assert red["rf_fz_peak_nominal_by_phase_n"]["fault"] == pytest.approx(40.0, rel=1e-6)
    assert red["rf_fz_peak_weighted_n"] == pytest.approx(4.0, rel=1e-4)
    assert red["rf_fz_peak_reduction_pct"] == pytest.approx(100 * (1 - 4.0 / 175.0), rel=1e-4)
    assert red["tau_f1_run_peak_nominal_nm"] == pytest.approx(12.1, rel=1e-4)
    assert red["tau_f1_run_peak_reduction_pct"] == pytest.approx(100 * (1 - 4.6 / 12.1), rel=1e-3)
