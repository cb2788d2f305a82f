"""Frequency-domain analysis: margins, identification and handling-qualities criteria.

The references are independent of the modules under test: python-control's
``margin``/``stability_margins``/``bandwidth``/``step_info``, closed-form or
root-found analytic values, and scipy simulations.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import optimize, signal

from pitchlab.analysis import frequency, handling, identify

OMEGA = np.logspace(-3, 3, 30001)  # rad/s


def _loops():
    s = control.tf("s")
    num, den = control.pade(0.05, 3)
    pade = control.tf(num, den)
    pi = 0.8 * (1 + 1 / (0.5 * s))
    servo = 20.0**2 / (s**2 + 2 * 0.6 * 20.0 * s + 20.0**2)
    return {
        "K/(s(s+1)(s+2))": 2.0 / (s * (s + 1) * (s + 2)),
        "PI x servo x Pade(50 ms) x integrator": pi * servo * pade * 4.0 / s,
        "GM infinite 2/(s(s+1))": 2.0 / (s * (s + 1)),
        "type 0, 10/((s+1)(0.1s+1)(0.05s+1))": 10.0 / ((s + 1) * (0.1 * s + 1) * (0.05 * s + 1)),
    }


def _response(sys, omega=OMEGA):
    return np.asarray(sys(1j * omega), dtype=complex)


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("name", list(_loops()))
def test_margins_match_python_control(name):
    sys = _loops()[name]
    gm, pm, wpc, wgc = control.margin(sys)
    m = frequency.margins(OMEGA, _response(sys))
    if np.isinf(gm):
        assert np.isinf(m.gain_margin) and np.isinf(m.gain_margin_db) and np.isnan(m.phase_crossover)
    else:
        assert _rel(m.gain_margin, gm) < 1e-3
        assert m.gain_margin_db == pytest.approx(20 * np.log10(gm), rel=1e-3, abs=1e-4)
        assert _rel(m.phase_crossover, wpc) < 1e-3
    assert _rel(m.phase_margin_deg, pm) < 1e-3
    assert _rel(m.gain_crossover, wgc) < 1e-3
    # Delay margin: PM(rad)/w_gc from python-control's numbers (0.10 has no DM) ...
    _, pm_s, _, _, wgc_s, _ = control.stability_margins(sys)
    assert _rel(m.delay_margin, np.radians(pm_s) / wgc_s) < 1e-3
    # ... and the defining property: that much extra delay leaves no phase margin.
    delayed = _response(sys) * np.exp(-1j * OMEGA * m.delay_margin)
    assert abs(frequency.margins(OMEGA, delayed).phase_margin_deg) < 0.05


def test_margins_of_the_textbook_loop_analytic():
    # K/(s(s+1)(s+2)) with K = 2: phase crossover sqrt(2) rad/s, GM = 6/K = 3.
    m = frequency.margins(OMEGA, frequency.frequency_response(([2.0], [1, 3, 2, 0]), OMEGA))
    assert m.phase_crossover == pytest.approx(np.sqrt(2), rel=1e-4)
    assert m.gain_margin == pytest.approx(3.0, rel=1e-4)


@pytest.mark.parametrize("name", [n for n in _loops() if "infinite" not in n])
def test_closed_loop_bandwidth_matches_python_control(name):
    t = control.feedback(_loops()[name], 1)
    bw = frequency.closed_loop_bandwidth(OMEGA, _response(t))
    assert _rel(bw, control.bandwidth(t)) < 1e-3


def test_frequency_response_callable_and_delay():
    w = np.array([0.5, 2.0])
    a = frequency.frequency_response(lambda s: 1 / (s + 1), w, delay=0.1)
    b = frequency.frequency_response(([1.0], [1.0, 1.0]), w) * np.exp(-0.1j * w)
    np.testing.assert_allclose(a, b)


# --------------------------------------------------------------------------- identification

DT = 0.01  # s


def _second_order():
    wn, zeta = 5.0, 0.4
    return signal.lti([wn**2], [1, 2 * zeta * wn, wn**2])


def test_identify_recovers_a_second_order_system_from_a_log_chirp():
    rng = np.random.default_rng(13)
    t = np.arange(0, 600, DT)
    u = identify.log_chirp(t, 0.03, 3.0, amplitude=1.0)
    _, y, _ = signal.lsim(_second_order(), u, t)
    y = y + 0.05 * rng.standard_normal(t.size)
    est = identify.identify(u, y, DT, nperseg=8192)
    _, truth = signal.freqresp(_second_order(), est.omega)
    band = (est.omega >= 0.3) & (est.omega <= 10) & (est.coherence > 0.9)
    assert band.sum() > 50
    err_db = 20 * np.log10(np.abs(est.response[band]) / np.abs(truth[band]))
    err_deg = np.degrees(np.angle(est.response[band] / truth[band]))
    assert np.max(np.abs(err_db)) < 1.0
    assert np.max(np.abs(err_deg)) < 5.0


def test_log_chirp_sweeps_its_band_and_multisine_has_its_rms():
    t = np.arange(0, 100, DT)
    x = identify.log_chirp(t, 0.1, 2.0, amplitude=2.0)
    assert np.max(np.abs(x)) <= 2.0 + 1e-12
    # instantaneous frequency from the analytic signal, near the start and the end
    f_inst = np.diff(np.unwrap(np.angle(signal.hilbert(x)))) / (2 * np.pi * DT)
    assert np.median(f_inst[2000:3000]) == pytest.approx(0.1 * 20 ** (25 / 100), rel=0.05)
    assert np.median(f_inst[7000:8000]) == pytest.approx(0.1 * 20 ** (75 / 100), rel=0.05)
    t = np.arange(0, 100, DT)
    f = np.arange(1, 201) / 100.0  # 0.01 to 2 Hz, periodic in the record
    m = identify.multisine(t, f, rms=0.5)
    assert np.sqrt(np.mean(m**2)) == pytest.approx(0.5, rel=1e-6)
    crest = np.max(np.abs(m)) / 0.5
    zero_phase = np.cos(2 * np.pi * np.outer(t, f)).sum(axis=1)
    assert crest < 2.0 < np.max(np.abs(zero_phase)) / np.sqrt(np.mean(zero_phase**2))


def test_broken_loop_joint_input_output_on_a_noisy_closed_loop():
    # Plant 5/(s(s+2)) discretised by ZOH, gain 2, unit feedback; disturbance noise
    # added at the plant output is fed back round the loop, which biases S_ev/S_ee.
    rng = np.random.default_rng(7)
    plant = signal.cont2discrete(([5.0], [1, 2, 0]), DT, method="zoh")
    num_d = np.trim_zeros(np.squeeze(plant[0]), "f")
    a, b, c, d = signal.tf2ss(num_d, plant[1])
    assert np.allclose(d, 0)
    kp = 2.0
    t = np.arange(0, 600, DT)
    r = identify.log_chirp(t, 0.03, 3.0, amplitude=1.0)
    noise = 0.3 * rng.standard_normal(t.size)
    x = np.zeros(a.shape[0])
    e = np.empty_like(t)
    v = np.empty_like(t)
    for k in range(t.size):
        v[k] = (c @ x)[0] + noise[k]
        e[k] = r[k] - v[k]
        x = a @ x + b[:, 0] * (kp * e[k])
    est = identify.broken_loop(r, e, v, DT, nperseg=8192)
    # plant[0] and plant[1] have equal length, so freqz's z^-1 reading is exact.
    _, h = signal.freqz(np.squeeze(plant[0]), plant[1], worN=est.omega * DT)
    truth = kp * h
    band = (est.omega >= 0.3) & (est.omega <= 10) & (est.coherence > 0.9)
    assert band.sum() > 50
    err_db = 20 * np.log10(np.abs(est.response[band]) / np.abs(truth[band]))
    err_deg = np.degrees(np.angle(est.response[band] / truth[band]))
    assert np.max(np.abs(err_db)) < 1.0
    assert np.max(np.abs(err_deg)) < 5.0
    # The direct open-loop estimate v/e is biased here: the noise is fed back.
    naive = identify.identify(e, v, DT, nperseg=8192)
    naive_db = 20 * np.log10(np.abs(naive.response[band]) / np.abs(truth[band]))
    assert np.max(np.abs(naive_db)) > np.max(np.abs(err_db))


# --------------------------------------------------------------------------- bandwidth criterion


def _analytic_bandwidth(gain_db, phase_deg):
    """w180, w135, gain-bandwidth and tau_p by root finding on closed forms."""
    w180 = optimize.brentq(lambda w: phase_deg(w) + 180, 1e-3, 1e3)
    w135 = optimize.brentq(lambda w: phase_deg(w) + 135, 1e-3, w180)
    target = gain_db(w180) + 6.0
    w_gain = optimize.brentq(lambda w: gain_db(w) - target, 1e-3, w180)
    tau_p = -(phase_deg(2 * w180) + 180.0) / (180.0 / np.pi * 2 * w180)
    return w180, w135, w_gain, tau_p


@pytest.mark.parametrize("wn,zeta,tau", [(4.0, 0.7, 0.08), (8.0, 0.5, 0.03)])
def test_pitch_bandwidth_of_a_delayed_second_order(wn, zeta, tau):
    def phase(w):
        return np.degrees(-np.arctan2(2 * zeta * wn * w, wn**2 - w**2) - tau * w)

    def gain(w):
        return 20 * np.log10(wn**2 / np.hypot(wn**2 - w**2, 2 * zeta * wn * w))

    w180, w135, w_gain, tau_p = _analytic_bandwidth(gain, phase)
    h = frequency.frequency_response(([wn**2], [1, 2 * zeta * wn, wn**2]), OMEGA, delay=tau)
    bw = handling.pitch_bandwidth(OMEGA, h)
    assert bw.omega_180 == pytest.approx(w180, rel=1e-4)
    assert bw.omega_bw_phase == pytest.approx(w135, rel=1e-4)
    assert bw.omega_bw_gain == pytest.approx(w_gain, rel=1e-4)
    assert bw.omega_bw == pytest.approx(min(w135, w_gain), rel=1e-4)
    assert bw.tau_p == pytest.approx(tau_p, rel=1e-4)


def test_pitch_bandwidth_of_an_attitude_response_with_an_integrator():
    # theta/Fs = e^{-0.1 s} / (s (s/10 + 1)): with phase(w180) = -pi, the closed form
    # is tau_p = tau/2 + (atan(2 w180/10) - atan(w180/10)) / (2 w180).
    tau = 0.1

    def phase(w):
        return -90 - np.degrees(np.arctan(w / 10) + tau * w)

    def gain(w):
        return -20 * np.log10(w * np.hypot(1, w / 10))

    w180, w135, w_gain, tau_p = _analytic_bandwidth(gain, phase)
    h = frequency.frequency_response(lambda s: 1 / (s * (s / 10 + 1)), OMEGA, delay=tau)
    bw = handling.pitch_bandwidth(OMEGA, h)
    assert bw.omega_180 == pytest.approx(w180, rel=1e-4)
    assert bw.omega_bw == pytest.approx(min(w135, w_gain), rel=1e-4)
    assert bw.tau_p == pytest.approx(tau_p, rel=1e-4)
    assert tau_p == pytest.approx(tau / 2 + (np.arctan(2 * w180 / 10) - np.arctan(w180 / 10)) / (2 * w180), rel=1e-9)


def test_pitch_bandwidth_refuses_a_response_that_never_reaches_180_deg():
    with pytest.raises(ValueError, match="-180"):
        handling.pitch_bandwidth(OMEGA, frequency.frequency_response(([1.0], [1.0, 1.0]), OMEGA))


# --------------------------------------------------------------------------- Level boundaries

EPS = 1e-6


@pytest.mark.parametrize("category,w_min,tau_max", [("A", 6.5, 0.12), ("C", 2.5, 0.12)])
def test_bandwidth_level_1_boundaries(category, w_min, tau_max):
    assert handling.bandwidth_level(w_min + EPS, tau_max - EPS, category) == 1
    assert handling.bandwidth_level(w_min - EPS, tau_max - EPS, category) != 1
    assert handling.bandwidth_level(w_min + EPS, tau_max + EPS, category) != 1
    assert handling.bandwidth_level(0.1, 0.5, category) == 3


def test_bandwidth_level_2_and_category_b():
    assert handling.bandwidth_level(5.0, 0.15, "A") == 2
    assert handling.bandwidth_level(3.9, 0.15, "A") == 3
    with pytest.raises(ValueError, match="category B"):
        handling.bandwidth_level(5.0, 0.1, "B")


@pytest.mark.parametrize("category,lo,hi", [("A", 0.28, 3.6), ("B", 0.085, 3.6), ("C", 0.16, 3.6)])
def test_cap_level_1_boundaries(category, lo, hi):
    assert handling.cap_level(lo + EPS, category) == 1
    assert handling.cap_level(lo - EPS, category) == 2
    assert handling.cap_level(hi - EPS, category) == 1
    assert handling.cap_level(hi + EPS, category) == 2
    assert handling.cap_level(10.0 + EPS, category) == 3


@pytest.mark.parametrize("category,lo,hi", [("A", 0.35, 1.30), ("B", 0.30, 2.0), ("C", 0.35, 1.30)])
def test_damping_level_1_boundaries(category, lo, hi):
    assert handling.damping_level(lo + EPS, category) == 1
    assert handling.damping_level(lo - EPS, category) == 2
    assert handling.damping_level(hi - EPS, category) == 1
    assert handling.damping_level(hi + EPS, category) in (2, 3)
    assert handling.damping_level(0.15 + EPS, category) == 3
    assert handling.damping_level(0.15 - EPS, category) == "beyond"


def test_short_period_level_and_cap():
    # omega_sp 3 rad/s, n/alpha 20 g/rad: CAP 0.45 (Level 1 in A); zeta 0.3: Level 2 in A.
    assert handling.cap(3.0, 20.0) == pytest.approx(0.45)
    assert handling.short_period_level(3.0, 0.7, 20.0, "A") == 1
    assert handling.short_period_level(3.0, 0.3, 20.0, "A") == 2
    assert handling.short_period_level(3.0, 0.1, 20.0, "A") == "beyond"


# --------------------------------------------------------------------------- Gibson dropback


@pytest.mark.parametrize("wn,zeta,t_theta2", [(3.0, 0.7, 0.8), (4.0, 0.5, 0.2), (2.0, 0.9, 0.5)])
def test_dropback_against_the_classical_formula_and_a_pulse_simulation(wn, zeta, t_theta2):
    q_sys = control.tf([t_theta2 * wn**2, wn**2], [1, 2 * zeta * wn, wn**2])
    t = np.arange(0, 40, 1e-3)
    _, q = control.step_response(q_sys, t)
    db = handling.dropback(t, q)
    assert db.q_ss == pytest.approx(1.0, rel=1e-6)
    assert db.dropback_ratio == pytest.approx(t_theta2 - 2 * zeta / wn, abs=1e-4)
    assert db.q_peak_ratio == pytest.approx(control.step_info(q_sys)["Peak"], rel=1e-3)
    # Pulse held 20 s, attitude from the q response integrated by lsim.
    theta_sys = signal.lti([t_theta2 * wn**2, wn**2], [1, 2 * zeta * wn, wn**2, 0])
    tp = np.arange(0, 60, 1e-3)
    u = (tp < 20.0).astype(float)
    _, theta, _ = signal.lsim(theta_sys, u, tp)
    after = tp >= 20.0
    release = theta[np.argmax(after)]
    assert (release - theta[-1]) == pytest.approx(db.dropback_ratio, abs=2e-3)
    assert (theta[after].max() - theta[-1]) == pytest.approx(db.peak_dropback_ratio, abs=2e-3)


def test_gibson_region_boundaries():
    assert handling.dropback_level(0.0 + EPS, 1.5) == 1
    assert handling.dropback_level(0.0 - EPS, 1.5) == "beyond"
    assert handling.dropback_level(0.25 - EPS, 1.5) == 1
    assert handling.dropback_level(0.25 + EPS, 1.5) == "beyond"
    assert handling.dropback_level(0.1, 3.0 - EPS) == 1
    assert handling.dropback_level(0.1, 3.0 + EPS) == "beyond"
