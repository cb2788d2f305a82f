"""The channel linearised (pitchlab.analysis.loop, .model, .excitation, the controllers' small_signal):
each linear block against the block that flies, stepped with small signals; the whole linear
loop against the flown bench loop; margins against python-control on the same loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

control = pytest.importorskip("control")

from pitchlab.analysis.excitation import design  # noqa: E402
from pitchlab.analysis.frequency import margins  # noqa: E402
from pitchlab.analysis.identify import broken_loop  # noqa: E402
from pitchlab.analysis.loop import LinearChannel, _series  # noqa: E402
from pitchlab.controllers.anfis import AnfisControllerParams, AnfisParams  # noqa: E402
from pitchlab.controllers.fuzzy_pid import FuzzyPIDParams, mamdani_gain_factors  # noqa: E402
from pitchlab.controllers.pid import PIDGains  # noqa: E402
from pitchlab.core.errors import PitchlabError  # noqa: E402
from pitchlab.gyro.presets import make_gyro  # noqa: E402
from pitchlab.plants.bench import BENCH, BenchParams  # noqa: E402
from pitchlab.blocks.servo import DCServo, ServoParams, state_space  # noqa: E402

DT = 1e-3
RNG_SEED = 20240613


def _channel(controller, placement="reference", gyro=None, every=1, dt=DT):
    params = ServoParams()
    a, b, _ = state_space(params, BENCH.load_stiffness_n_m_per_rad)
    gyro = gyro if gyro is not None else make_gyro("ideal", seed=1).small_signal()
    return LinearChannel(dt=dt, servo_a=a, servo_b=b, gear_ratio=params.gear_ratio, gyro=gyro, placement=placement,
                         ktr_pitch_v_per_rad=0.1 / math.radians(1.0), ktr_followup_v_per_rad=0.1 / math.radians(1.0),
                         ksa=BENCH.amplifier.ksa, controller=controller, controller_every=every)


def _simulate(block, u):
    """A discrete (A, B, C, D) driven by ``u`` from rest."""
    a, b, c, d = block
    x = np.zeros(a.shape[0])
    out = []
    for uk in u:
        out.append((c @ x + d @ np.atleast_1d(uk)).ravel())
        x = a @ x + b @ np.atleast_1d(uk)
    return np.array(out)


def test_servo_block_matches_the_dc_servo_stepped():
    rng = np.random.default_rng(RNG_SEED)
    va = rng.normal(0.0, 0.5, 400)
    ch = _channel(PIDGains(kp=1.0, ki=0.0).small_signal())
    lin = _simulate(ch.plant(), va)[:, 0]
    servo = DCServo(ServoParams(), BENCH.load_stiffness_n_m_per_rad)  # no friction
    angles = [0.0]
    for v in va[:-1]:
        angles.append(servo.step(DT, v))
    np.testing.assert_allclose(lin, angles, rtol=1e-9, atol=1e-12)


def test_gyro_small_signal_matches_the_reduced_gyro_stepped():
    gyro = make_gyro("thesis", seed=3)
    ch = _channel(PIDGains(kp=1.0, ki=0.0).small_signal(), placement="reference", gyro=gyro.small_signal())
    rng = np.random.default_rng(RNG_SEED)
    rate = rng.normal(0.0, 0.05, 500)
    lin = _simulate(ch.reference(), rate)[:, 0]
    gyro.reset(0.0)
    out = np.array([gyro.step(DT, w) for w in rate])
    bias = out[0] - lin[0]  # the preset's constant offset (no first-order part)
    np.testing.assert_allclose(out - bias, lin, rtol=0, atol=2e-6 * np.max(np.abs(lin)))


def test_pid_small_signal_is_the_stepped_controller():
    gains = PIDGains(kp=0.9, ki=2.0, kd=0.1, derivative_filter_s=0.01, output_limit_v=100.0)
    ch = _channel(gains.small_signal())
    rng = np.random.default_rng(RNG_SEED)
    e = rng.normal(0.0, 0.1, 300)
    e[0] = 0.0  # the controller starts with no derivative kick: as from rest
    from scipy.signal import lfilter

    num, den = ch.controller_tf()
    lin = lfilter(num, den, e)
    ctl = gains.build()
    np.testing.assert_allclose([ctl.step(DT, x) for x in e], lin, rtol=1e-10, atol=1e-12)


def test_fuzzy_small_signal_is_the_exact_centroid_gains_at_rest_and_the_stepped_law():
    base = PIDGains(kp=0.9, ki=2.0, kd=0.1, output_limit_v=0.5)
    params = FuzzyPIDParams.from_gains(base, "pid", "normalised")
    ss = params.small_signal()
    factors = mamdani_gain_factors(np.array([0.0]), np.array([0.0]), "pid")  # the exact centroid, no surface
    for gain, value in (("kp", ss.kp), ("ki", ss.ki), ("kd", ss.kd)):
        a, b = params.reading.gain_map("pid", gain)
        assert value == pytest.approx(getattr(base, gain) * (a + b * float(factors[gain][0])), rel=1e-3)
    assert not ss.exact
    # a tiny sinusoid through the flown controller follows the local description
    t = np.arange(2000) * DT
    e = 1e-6 * params.error_range_v * np.sin(2 * np.pi * 3.0 * t)
    from scipy.signal import lfilter

    num, den = _channel(ss).controller_tf()
    ctl = params.build()
    out = np.array([ctl.step(DT, x) for x in e])
    lin = lfilter(num, den, e)
    assert np.max(np.abs(out - lin)) < 1e-2 * np.max(np.abs(lin))


def test_anfis_small_signal_on_a_one_rule_fis_is_its_plane():
    # one rule: F(x, y) = p x + q y + r everywhere; steady point F(0, ie0) = 0 at ie0 = -r / q
    fis = AnfisParams(centers=((0.0,), (0.0,)), sigmas=((1.0,), (1.0,)), rules=((0, 0),),
                      consequents=((0.7, 1.3, 0.26),))
    ss = AnfisControllerParams(fis, PIDGains(kp=0.1, ki=0.1)).small_signal()
    assert ss.kp == pytest.approx(0.7, rel=1e-8) and ss.ki == pytest.approx(1.3, rel=1e-8) and ss.kd == 0.0
    assert ss.operating_point["error_integral_v_s"] == pytest.approx(-0.2, rel=1e-9)
    ss = AnfisControllerParams(fis, PIDGains(kp=0.1, ki=0.4), inputs="e_de_i").small_signal()
    assert (ss.kp, ss.kd, ss.ki) == pytest.approx((0.7, 1.3, 0.4), rel=1e-8)


def test_anfis_without_a_steady_point_is_refused():
    fis = AnfisParams(centers=((0.0,), (0.0,)), sigmas=((1.0,), (1.0,)), rules=((0, 0),),
                      consequents=((0.7, 0.0, 0.26),))  # F(0, ie) = 0.26 for every ie
    with pytest.raises(PitchlabError, match="no steady point"):
        AnfisControllerParams(fis, PIDGains(kp=0.1, ki=0.1)).small_signal()


@pytest.mark.parametrize("placement", ["reference", "feedback"])
def test_linear_loop_is_the_flown_bench_loop_without_friction(placement):
    """The whole loop: the bench flown by pitchlab.flight.run.simulate (dry friction off, ideal gyro, a
    0.05 deg step, far inside every limit) against the linear closed loop's response."""
    from pitchlab.analysis.model import linear_channel
    from pitchlab.api import resolve_settings
    from pitchlab.flight.run import simulate
    from pitchlab.flight.scenarios import load_scenario

    bench = BenchParams(coulomb_friction_n_m=0.0)
    sc = load_scenario("thesis_12p5deg_bench")
    # the step at 0.2 s: the PID starts with no derivative kick (its first error is its previous)
    sc = replace(sc, events=tuple(replace(ev, time_s=0.2, sets=tuple(replace(s, value=0.05) for s in ev.sets))
                                  for ev in sc.events[:1]), end_s=1.5)
    settings = resolve_settings(sc, controller="pid", gyro_preset="ideal", gyro_placement=placement)
    gains = PIDGains(kp=0.207, ki=2.067, kd=1.7e-3, output_limit_v=1.0)
    run = simulate(sc, settings, gains, bench=bench)
    assert run.ok
    theta = np.radians(run.history["theta_deg"].to_numpy())
    cmd = np.radians(run.history["theta_cmd_deg"].to_numpy())
    model = linear_channel(sc, settings, gains, bench=bench)
    sys = model.channel.closed_loop()
    resp = control.forced_response(sys, T=np.arange(len(cmd)) * sc.dt_s, U=np.vstack([cmd, np.zeros_like(cmd)]))
    np.testing.assert_allclose(theta, resp.outputs[0], rtol=0, atol=2e-4 * np.radians(0.05))


def test_margins_of_the_linear_loop_match_python_control():
    """The loop evaluated by python-control (its StateSpace and TransferFunction, piece by piece)
    and its margins by python-control's stability_margins on that frequency response, against
    LinearChannel.broken_loop and frequency.margins."""
    ch = _channel(PIDGains(kp=0.5, ki=2.0, kd=0.01).small_signal(), placement="feedback")
    w = np.logspace(-1, math.log10(0.99 * math.pi / ch.dt), 4000)
    z = np.exp(1j * w * ch.dt)
    m_sys = control.ss(*_series(ch.sensor(), ch.plant()), ch.dt)
    c_sys = control.tf(*ch.controller_tf(), ch.dt)
    l_pc = ch.ksa * ch.ktr_followup_v_per_rad * np.array([complex(m_sys(zi)) * complex(c_sys(zi)) for zi in z])
    np.testing.assert_allclose(ch.broken_loop(w), l_pc, rtol=1e-6)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(l_pc, w))
    m = margins(w, ch.broken_loop(w))
    assert m.gain_margin == pytest.approx(gm, rel=2e-3)
    assert m.phase_margin_deg == pytest.approx(pm, rel=2e-3)
    assert m.gain_crossover == pytest.approx(wgc, rel=2e-3)
    assert m.phase_crossover == pytest.approx(wpc, rel=2e-3)
    # the closed loop built by interconnection agrees: r -> Va is 1 / (1 + L)
    np.testing.assert_allclose(ch.response(w, 4, 1), 1.0 / (1.0 + ch.broken_loop(w)), rtol=1e-8)


def test_controller_every_m_frames_is_its_law_at_m_dt_times_the_hold():
    ss = PIDGains(kp=0.5, ki=2.0, kd=0.01).small_signal()
    one, two = _channel(ss, every=1, dt=2 * DT), _channel(ss, every=2, dt=DT)
    w = np.array([1.0, 10.0, 50.0])
    z1, z2 = np.exp(1j * w * 2 * DT), np.exp(1j * w * DT)
    c1 = np.polyval(*[one.controller_tf()[0]], z1) / np.polyval(one.controller_tf()[1], z1)
    c2 = np.polyval(two.controller_tf()[0], z2) / np.polyval(two.controller_tf()[1], z2)
    np.testing.assert_allclose(c2, c1 * (1.0 + np.exp(-1j * w * DT)) / 2.0, rtol=1e-10)


def test_excitation_lines_and_refusals():
    x = design(1 / 120, (0.3, 20.0))
    assert x.omega[0] >= 0.25 and x.omega[-1] <= 20.0 * 1.0001
    assert np.all(np.diff(x.harmonics) >= 2)
    s = x.signal()
    assert len(s) == x.frames
    np.testing.assert_allclose(s[:x.period_frames], s[x.period_frames:2 * x.period_frames])
    assert np.sqrt(np.mean(s[:x.period_frames] ** 2)) == pytest.approx(x.rms, rel=1e-9)
    with pytest.raises(PitchlabError, match="frame rate allows"):
        design(1 / 120, (0.3, 100.0))
    with pytest.raises(PitchlabError, match="frame rate allows"):
        design(1 / 120, (0.3, 50.0), controller_dt=1 / 30)
    with pytest.raises(PitchlabError, match="resolves"):
        design(1 / 120, (1e-4, 10.0))


def test_multisine_broken_loop_recovers_a_known_discrete_loop_with_noise():
    """A known discrete loop L(z) (a lag, an integrator and a delay), closed with noise fed in
    inside the loop; the multisine at the junction and the joint-input-output estimate recover
    L within 1 dB and 5 deg at every line with coherence > 0.9."""
    dt = 0.01
    x = design(dt, (0.3, 30.0)).scaled(0.05)
    r = x.signal()
    rng = np.random.default_rng(RNG_SEED)
    noise = rng.normal(0.0, 0.02, r.size)
    # L(z) = k dt z^-1 / (1 - z^-1) * (1 - p) / (1 - p z^-1), p = exp(-dt / 0.1)
    k, p = 4.0, math.exp(-dt / 0.1)
    e, v = np.zeros_like(r), np.zeros_like(r)
    integ = lag = 0.0
    for i in range(r.size):
        v[i] = lag + noise[i]
        e[i] = r[i] - v[i]
        integ += k * dt * e[i]
        lag = p * lag + (1 - p) * integ
    est = broken_loop(r[x.first_frame:], e[x.first_frame:], v[x.first_frame:], dt, nperseg=x.period_frames)
    idx = np.asarray(x.harmonics) - 1
    z = np.exp(1j * est.omega[idx] * dt)
    true = k * dt * (1 - p) * z ** -1 / ((1 - z ** -1) * (1 - p * z ** -1))
    good = est.coherence[idx] > 0.9
    assert good.sum() > 0.8 * len(idx)
    ratio = est.response[idx][good] / true[good]
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0


def test_a_channel_with_another_controller_has_its_own_closed_loop():
    """dataclasses.replace() of a channel must not carry the closed loop cached for the old
    controller: a robust tuning swaps each candidate's controller into one channel, and a
    shared cache gave every candidate after the first the first one's Level."""
    from dataclasses import replace

    first = _channel(PIDGains(kp=0.207, ki=2.067).small_signal())
    first.closed_loop()                                   # cached for the first controller
    other = PIDGains(kp=0.5, ki=0.5, kd=1e-3).small_signal()
    swapped = replace(first, controller=other)
    fresh = _channel(other)
    assert np.allclose(np.sort_complex(swapped.closed_loop_poles()), np.sort_complex(fresh.closed_loop_poles()))
    a, b = np.sort_complex(swapped.closed_loop_poles()), np.sort_complex(first.closed_loop_poles())
    assert a.shape != b.shape or not np.allclose(a, b)   # PID's loop has a state more than PI's
