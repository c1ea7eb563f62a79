"""The batched EKF (shipekf.filters.batch) against the filterpy loop (shipekf.run_ekf), run by run."""
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from shipekf import ImuData, Scenario, run_ekf, simulate
from shipekf.core.conventions import wrap_angle
from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
from shipekf.study.metrics import rmse

DURATION = 12.0
SEEDS = (0, 1, 2)


def _sims(beaufort, seeds=SEEDS, duration=DURATION):
    sc = Scenario.paper().at_beaufort(beaufort).replace(duration=duration)
    return sc, [simulate(sc, s) for s in seeds]


def _jittered(imu: ImuData, seed: int) -> ImuData:
    """The same readings on non-uniform times (each run its own jitter)."""
    rng = np.random.default_rng(seed)
    dt = np.diff(imu.t) * rng.uniform(0.7, 1.3, size=len(imu) - 1)
    return ImuData(np.concatenate([[imu.t[0]], imu.t[0] + np.cumsum(dt)]), imu.gyro, imu.accel)


@pytest.mark.parametrize("beaufort", [3, 8])
@pytest.mark.parametrize("yaw_source", ["gyro-integrated", "none"])
def test_batch_agrees_with_filterpy_on_every_run(beaufort, yaw_source):
    sc, sims = _sims(beaufort)
    cfg = sc.ekf.replace(yaw_source=yaw_source)
    est = run_ekf_batch([s.imu for s in sims], cfg)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, cfg)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.gyro_bias[i], ref.gyro_bias, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.P[i], ref.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(est.innovation[i, 1:], ref.innovation[1:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.innovation_cov[i], ref.innovation_cov, rtol=0, atol=1e-12)


@pytest.mark.parametrize("yaw_source", ["gyro-integrated", "none"])
def test_batch_agrees_on_non_uniform_times_per_run(yaw_source):
    sc, sims = _sims(6)
    imus = [_jittered(s.imu, 100 + i) for i, s in enumerate(sims)]
    assert not any(i.is_uniform for i in imus)
    assert not np.allclose(imus[0].t, imus[1].t)
    cfg = sc.ekf.replace(yaw_source=yaw_source)
    est = run_ekf_batch(imus, cfg, store="std")
    for i, imu in enumerate(imus):
        ref = run_ekf(imu, cfg)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.std_[i], ref.std, rtol=0, atol=1e-9)


def test_batch_metrics_rmse_equals_rmse_of_run_ekf():
    sc, sims = _sims(6)
    bm = ekf_batch_metrics([s.imu for s in sims], np.stack([s.euler for s in sims]),
                           np.stack([s.gyro_bias for s in sims]), sc.ekf)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, sc.ekf)
        np.testing.assert_allclose(bm.rmse[i], rmse(ref.euler, sim.euler), rtol=1e-9, atol=1e-12)
        bias = np.sqrt(np.mean((ref.gyro_bias - sim.gyro_bias) ** 2, axis=0))
        np.testing.assert_allclose(bm.bias_rmse[i], bias, rtol=1e-9, atol=1e-15)


def test_batch_metrics_nees_nis_equal_a_direct_computation():
    sc, sims = _sims(7, seeds=(4, 5), duration=6.0)
    cfg = sc.ekf
    te, tb = np.stack([s.euler for s in sims]), np.stack([s.gyro_bias for s in sims])
    bm = ekf_batch_metrics([s.imu for s in sims], te, tb, cfg)
    n = len(sims[0].t)
    nees_t, att_t, nis_t = np.zeros(n), np.zeros(n), np.zeros(n)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, cfg)
        e = np.concatenate([ref.euler - sim.euler, ref.gyro_bias - sim.gyro_bias], axis=1)
        e[:, 2] = wrap_angle(e[:, 2])
        nees = np.array([e[k] @ np.linalg.inv(ref.P[k]) @ e[k] for k in range(n)])
        att = np.array([e[k, :2] @ np.linalg.inv(ref.P[k, :2, :2]) @ e[k, :2] for k in range(n)])
        y, S = ref.innovation, ref.innovation_cov
        nis = np.array([0.0] + [y[k] @ np.linalg.inv(S[k]) @ y[k] for k in range(1, n)])
        np.testing.assert_allclose(bm.nees[i], nees.mean(), rtol=1e-7)
        np.testing.assert_allclose(bm.nees_att[i], att.mean(), rtol=1e-7)
        np.testing.assert_allclose(bm.nis[i], nis[1:].mean(), rtol=1e-7)
        nees_t += nees
        att_t += att
        nis_t += nis
    np.testing.assert_allclose(bm.nees_sum_t, nees_t, rtol=1e-7)
    np.testing.assert_allclose(bm.nees_att_sum_t, att_t, rtol=1e-7)
    np.testing.assert_allclose(bm.nis_sum_t, nis_t, rtol=1e-7, atol=1e-12)
    assert bm.nis_sum_t[0] == 0.0
    assert bm.m == 3


@pytest.mark.parametrize("yaw_source", ["gyro-integrated", "none", "magnetometer"])
def test_results_do_not_depend_on_the_block_size(monkeypatch, yaw_source):
    """Inputs and outputs are made in blocks of samples (batch._Inputs, batch._Blocked);
    blocks of 16 samples give bit for bit what one block for the whole record gives."""
    from shipekf.filters import batch

    mag = {"sensor.mag_model": "earth"} if yaw_source == "magnetometer" else {}
    sc = Scenario.paper().replace(duration=10.0, **mag)
    sims = [simulate(sc, s) for s in (0, 1, 2)]
    cfg = sc.ekf.replace(yaw_source=yaw_source, adaptive_r=1e3)
    imus = [s.imu for s in sims]
    te, tb = np.stack([s.euler for s in sims]), np.stack([s.gyro_bias for s in sims])
    whole = run_ekf_batch(imus, cfg, store="full"), ekf_batch_metrics(imus, te, tb, cfg)
    monkeypatch.setattr(batch, "BLOCK_ELEMENTS", 3 * 16)
    assert batch._Inputs(imus, len(imus[0]), cfg).block == 16 < len(imus[0]) // 4
    blocks = run_ekf_batch(imus, cfg, store="full"), ekf_batch_metrics(imus, te, tb, cfg)
    for name in ("euler", "gyro_bias", "P", "innovation", "innovation_cov", "singular"):
        np.testing.assert_array_equal(getattr(blocks[0], name), getattr(whole[0], name), err_msg=name)
    for name in ("rmse", "nees", "nees_att", "nis", "nees_sum_t", "nis_sum_t", "final_std"):
        np.testing.assert_array_equal(getattr(blocks[1], name), getattr(whole[1], name), err_msg=name)


def test_tiny_measurement_noise_still_agrees_and_keeps_p_positive():
    """The batched update P - W W^T (batch_kernel) is not the Joseph form in floating point;
    at R = (1e-7 rad)^2, a tenth of a microdegree, it still matches filterpy's Joseph form."""
    sc = Scenario.paper().replace(duration=30.0)
    cfg = sc.ekf.replace(r_std=(1e-7, 1e-7, 1e-7))
    sims = [simulate(sc, s) for s in (0, 1)]
    est = run_ekf_batch([s.imu for s in sims], cfg)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, cfg)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.gyro_bias[i], ref.gyro_bias, rtol=0, atol=1e-9)
        assert (np.linalg.eigvalsh(est.P[i]) > 0).all()
        np.testing.assert_array_equal(est.P[i], np.swapaxes(est.P[i], 1, 2))  # symmetric exactly


def _spd(rng, b, n=6):
    a = rng.normal(size=(b, n, n))
    return a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(n)


def test_kernel_quadratic_forms():
    from shipekf.filters import batch_kernel as k

    rng = np.random.default_rng(3)
    for p in _spd(rng, 5):
        x = rng.normal(size=6)
        full, lead = k.quad_forms(p, x)
        np.testing.assert_allclose(full, x @ np.linalg.solve(p, x), rtol=1e-12)
        np.testing.assert_allclose(lead, x[:2] @ np.linalg.solve(p[:2, :2], x[:2]), rtol=1e-12)


@pytest.mark.parametrize("m", [2, 3])
def test_kernel_update_is_the_kalman_update(m):
    """x + K y and P - K S K^T (= the Joseph form) with K = P H^T S^-1, and y^T S^-1 y."""
    from shipekf.filters import batch_kernel as k

    rng = np.random.default_rng(4)
    H = np.eye(6)[:m]
    for P0 in _spd(rng, 4):
        x0, y, r2 = rng.normal(size=6), rng.normal(size=m), rng.uniform(0.1, 1.0, size=m)
        x, P = x0.copy(), P0.copy()
        S, v = np.empty((m, m)), np.empty(m)
        k.update(x, P, y, r2, m, S, v)
        S_ref = H @ P0 @ H.T + np.diag(r2)
        K = P0 @ H.T @ np.linalg.inv(S_ref)
        IKH = np.eye(6) - K @ H
        joseph = IKH @ P0 @ IKH.T + K @ np.diag(r2) @ K.T
        np.testing.assert_allclose(x, x0 + K @ y, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(P, joseph, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(P, P.T)
        np.testing.assert_allclose(S, S_ref, rtol=1e-15)
        np.testing.assert_allclose(v @ v, y @ np.linalg.solve(S_ref, y), rtol=1e-12)


def test_streamed_lowpass_equals_one_call():
    from shipekf.filters.measurements import LowpassStream, lowpass

    x = np.random.default_rng(5).normal(size=(257, 3, 4))
    lp = LowpassStream(50.0, 5.0, 4)
    pieces = [lp(x[a:b]) for a, b in ((0, 1), (1, 100), (100, 101), (101, 257))]
    np.testing.assert_array_equal(np.concatenate(pieces), lowpass(x, 50.0, 5.0, 4))
    np.testing.assert_array_equal(LowpassStream(50.0, 0.0)(x), x)


def test_imu_intervals_are_computed_once_and_read_only():
    imu = simulate(Scenario.paper().replace(duration=2.0), 0).imu
    assert imu.dt is imu.dt
    np.testing.assert_array_equal(imu.dt, np.diff(imu.t))
    assert imu.fs == 1.0 / np.median(np.diff(imu.t))
    with pytest.raises(ValueError, match="read-only"):
        imu.dt[0] = 1.0


def test_readings_with_no_lateral_or_vertical_force_agree():
    """f_y = f_z = 0 (the x axis vertical) takes the trig fallback of the kernel's yaw (batch_kernel.run_block)."""
    imu = simulate(Scenario.paper().replace(duration=6.0), 0).imu
    acc = imu.accel.copy()
    acc[100:110] = [[-9.81, 0.0, 0.0]] * 10
    odd = ImuData(imu.t, imu.gyro, acc)
    cfg = Scenario.paper().ekf.replace(lowpass_hz=0.0)
    ref = run_ekf(odd, cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # no 0/0 warning from the shortcut it replaces
        est = run_ekf_batch([odd, imu], cfg)
    assert abs(ref.innovation[105, 1]) > 1.0   # the pitch measurement is -90 deg there
    np.testing.assert_allclose(est.euler[0], ref.euler, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est.innovation[0, 1:], ref.innovation[1:], rtol=0, atol=1e-9)


def test_shared_times_give_the_same_bits_as_per_run_intervals(monkeypatch):
    """Runs with equal times take dt as one number per step (batch._Inputs.shared_t)."""
    from shipekf.filters import batch

    sc = Scenario.paper().replace(duration=8.0)
    imus = [simulate(sc, s).imu for s in (0, 1, 2)]
    assert batch._Inputs(imus, len(imus[0]), sc.ekf).shared_t
    shared = run_ekf_batch(imus, sc.ekf, store="std")
    init = batch._Inputs.__init__

    def per_run(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.shared_t = False

    monkeypatch.setattr(batch._Inputs, "__init__", per_run)
    apart = run_ekf_batch(imus, sc.ekf, store="std")
    for name in ("euler", "gyro_bias", "std_", "innovation"):
        np.testing.assert_array_equal(getattr(apart, name), getattr(shared, name), err_msg=name)


def test_kernel_steps_like_the_filterpy_object():
    """The compiled predict and update (batch_kernel), one step at a time, against AttitudeEKF
    with each step's own dt and an explicit R on some steps, from states in the singular band
    too (prediction evaluated at the band's edge) and through the canonical-range flip."""
    from shipekf import EkfConfig
    from shipekf.filters import batch_kernel as k
    from shipekf.filters.ekf import AttitudeEKF

    rng = np.random.default_rng(7)
    cfg = EkfConfig()
    q, r2_cfg = np.asarray(cfg.q_psd), np.square(cfg.r_std)
    S, v = np.empty((3, 3)), np.empty(3)
    for x_start in ([0.1, -0.2, 0.3, 0, 0, 0], [0.2, 1.53, -0.4, 0.01, 0, 0], [0.1, -1.56, 3.1, 0, 0.01, 0]):
        ref = AttitudeEKF(cfg, x0=np.array(x_start, dtype=float))
        x, P = np.array(x_start, dtype=float), ref.P.copy()
        for step in range(40):
            u, dt = rng.normal(scale=0.1, size=3), rng.uniform(0.01, 0.03)
            z = rng.normal(scale=0.2, size=3) + np.asarray(x_start[:3])
            r2 = rng.uniform(1e-3, 1e-2, size=3) if step % 3 else r2_cfg
            sing = k.predict(x, P, u[0], u[1], u[2], dt, q)
            ref.predict(u, dt)
            assert sing == ref.singular
            np.testing.assert_allclose(x, ref.x[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(P, ref.P, rtol=0, atol=1e-12)
            y = z - x[:3]
            y[0], y[2] = k._wrap_large(y[0]), k._wrap_large(y[2])
            k.update(x, P, y, r2, 3, S, v)
            k.canonicalize(x, P)
            ref.update_angles(z, np.diag(r2))
            np.testing.assert_allclose(x, ref.x[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(P, ref.P, rtol=0, atol=1e-12)
            np.testing.assert_allclose(y, ref.y[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(S, ref.S, rtol=0, atol=1e-12)


def test_single_run_compiled_engine_equals_filterpy():
    """run_ekf(engine="compiled") = run_ekf_batch with one run, against the filterpy loop."""
    sc = Scenario.paper().at_beaufort(7).replace(duration=30.0)
    imu = simulate(sc, 3).imu
    ref, fast = run_ekf(imu, sc.ekf), run_ekf(imu, sc.ekf, engine="compiled")
    for name in ("euler", "gyro_bias", "P", "innovation_cov", "singular"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(fast.innovation[1:], ref.innovation[1:], rtol=0, atol=1e-9)
    assert np.isnan(fast.innovation[0]).all() and fast.euler.shape == ref.euler.shape
    with pytest.raises(ValueError, match="engine = 'numpy' is not allowed"):
        run_ekf(imu, sc.ekf, engine="numpy")
    with pytest.raises(ValueError, match="not allowed by the compiled engine"):
        run_ekf(imu, sc.ekf, jacobian=lambda x, u: np.zeros((6, 6)), engine="compiled")


def test_the_papers_printed_jacobian_compiled_equals_filterpy():
    """Chapter 4's comparison: the matrix as printed (kinematics.paper_jacobian), compiled."""
    from shipekf.filters.kinematics import paper_jacobian

    sc, sims = _sims(6, seeds=(0, 1))
    est = run_ekf_batch([s.imu for s in sims], sc.ekf, jacobian=paper_jacobian)
    right = run_ekf_batch([s.imu for s in sims], sc.ekf)
    for i, sim in enumerate(sims):
        ref = run_ekf(sim.imu, sc.ekf, jacobian=paper_jacobian)
        np.testing.assert_allclose(est.euler[i], ref.euler, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.gyro_bias[i], ref.gyro_bias, rtol=0, atol=1e-9)
        np.testing.assert_allclose(est.P[i], ref.P, rtol=0, atol=1e-12)
        assert np.abs(est.P[i] - right.P[i]).max() > 1e-9     # the printed matrix does change P


# ---- the unrolled arithmetic (shipekf.filters.batch_step) is the loops', bit for bit
def _loops_propagate(P, D, q, dt):
    """P + DP + DP^T + D P D^T + diag(q) dt as the loops the unrolled code replaced (plain Python floats)."""
    cols = (0, 1, 3, 4, 5)
    DP = [[sum_seq(D[i][k] * P[k][j] for k in cols) for j in range(6)] for i in range(3)]
    out = [[0.0] * 6 for _ in range(6)]
    for i in range(6):
        for j in range(i, 6):
            v = P[i][j]
            if i < 3:
                v += DP[i][j]
                if j < 3:
                    v += DP[j][i] + sum_seq(DP[i][k] * D[j][k] for k in cols)
            if i == j:
                v += q[i] * dt
            out[i][j] = out[j][i] = v
    return out


def sum_seq(terms):
    """Left to right, starting from the first term (as ``a + b + c`` in the loops)."""
    terms = list(terms)
    s = terms[0]
    for t in terms[1:]:
        s = s + t
    return s


def _loops_cholesky(A, m):
    L = [[0.0] * m for _ in range(m)]
    for j in range(m):
        d = A[j][j]
        for k in range(j):
            d -= L[j][k] * L[j][k]
        L[j][j] = math.sqrt(d)
        for i in range(j + 1, m):
            s = A[i][j]
            for k in range(j):
                s -= L[i][k] * L[j][k]
            L[i][j] = s / L[j][j]
    return L


def _loops_update(x, P, y, r2, m):
    S = [[P[i][j] + (r2[i] if i == j else 0.0) for j in range(m)] for i in range(m)]
    L = _loops_cholesky(S, m)
    W, v = [[0.0] * 6 for _ in range(m)], [0.0] * m
    for j in range(m):
        inv = 1.0 / L[j][j]
        for c in range(6):
            s = P[j][c]
            for k in range(j):
                s -= L[j][k] * W[k][c]
            W[j][c] = s * inv
        s = y[j]
        for k in range(j):
            s -= L[j][k] * v[k]
        v[j] = s * inv
    x = [x[a] + sum_seq([0.0] + [W[j][a] * v[j] for j in range(m)]) for a in range(6)]
    P = [[P[a][c] - sum_seq([0.0] + [W[j][min(a, c)] * W[j][max(a, c)] for j in range(m)]) for c in range(6)]
         for a in range(6)]
    return x, P, S, v


def _loops_quad_forms(P, e):
    L = _loops_cholesky(P, 6)
    full, part, w = 0.0, 0.0, [0.0] * 6
    for j in range(6):
        s = e[j]
        for k in range(j):
            s -= L[j][k] * w[k]
        w[j] = s / L[j][j]
        full += w[j] * w[j]
        if j == 1:
            part = full
    return full, part


def test_the_unrolled_steps_are_the_loops_bit_for_bit():
    from shipekf.filters import batch_step as st

    rng = np.random.default_rng(11)
    for P0 in _spd(rng, 6):
        P0 = P0 * 1e-3
        D = rng.normal(scale=0.02, size=(3, 6))
        D[:, 2] = 0.0
        q, dt = rng.uniform(1e-8, 1e-6, size=6), 0.02
        P = P0.copy()
        st.propagate(P, *[D[i, k] for i in range(3) for k in (0, 1, 3, 4, 5)], q, dt)
        np.testing.assert_array_equal(P, np.array(_loops_propagate(P0.tolist(), D.tolist(), q.tolist(), dt)))
        for m in (2, 3):
            x0, y, r2 = rng.normal(size=6), rng.normal(size=m), rng.uniform(1e-4, 1e-2, size=m)
            x, P, S, v = x0.copy(), P0.copy(), np.empty((m, m)), np.empty(m)
            (st.update3 if m == 3 else st.update2)(x, P, *y, *r2, S, v)
            xr, Pr, Sr, vr = _loops_update(x0.tolist(), P0.tolist(), y.tolist(), r2.tolist(), m)
            for got, want in ((x, xr), (P, Pr), (S, Sr), (v, vr)):
                np.testing.assert_array_equal(got, np.array(want))
        e = rng.normal(size=6)
        assert st.quad_forms(P0, *e) == _loops_quad_forms(P0.tolist(), e.tolist())


def test_the_generated_step_module_is_what_its_script_writes(repo_root):
    proc = subprocess.run([sys.executable, str(repo_root / "scripts" / "gen_ekf_step.py"), "--check"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
