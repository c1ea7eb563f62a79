"""Process model f(x, u) of eqs. (3)-(6) and its Jacobian: analytic, sympy, finite differences."""
import numpy as np
import pytest

from shipekf.core import conventions as cv
from shipekf.filters.kinematics import (
    PAPER_JACOBIAN_ERRORS,
    euler_rates,
    jacobian,
    paper_jacobian,
    symbolic_jacobian,
)


def random_states(n, seed=0):
    """n states (roll, pitch within +-60 deg, any yaw, biases +-0.05 rad/s) and gyro readings."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([
        rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-np.pi, np.pi, n),
        rng.uniform(-0.05, 0.05, (n, 3)),
    ])
    u = rng.uniform(-1.0, 1.0, (n, 3))
    return x, u


def test_euler_rates_matches_eqs_3_to_6():
    x = np.array([0.3, -0.2, 1.0, 0.01, -0.02, 0.03])
    u = np.array([0.1, 0.2, -0.3])
    p, q, r = u - x[3:]
    phi, th = x[0], x[1]
    expected = [p + q * np.sin(phi) * np.tan(th) + r * np.cos(phi) * np.tan(th),
                q * np.cos(phi) - r * np.sin(phi),
                q * np.sin(phi) / np.cos(th) + r * np.cos(phi) / np.cos(th), 0, 0, 0]
    np.testing.assert_allclose(euler_rates(x, u), expected, rtol=1e-14, atol=1e-15)


def test_euler_rates_inverts_body_rates():
    x, _ = random_states(20, seed=1)
    euler_dot = np.random.default_rng(2).normal(size=(20, 3))
    omega = cv.body_rates_from_euler_rates(x[:, :3], euler_dot)
    np.testing.assert_allclose(euler_rates(x, omega + x[:, 3:])[:, :3], euler_dot, rtol=1e-10, atol=1e-12)


def test_batch_shapes_and_broadcasting():
    x, u = random_states(12)
    xb, ub = x.reshape(3, 4, 6), u.reshape(3, 4, 3)
    assert euler_rates(xb, ub).shape == (3, 4, 6)
    assert jacobian(xb, ub).shape == (3, 4, 6, 6)
    assert paper_jacobian(xb, ub).shape == (3, 4, 6, 6)
    np.testing.assert_array_equal(jacobian(xb, ub)[1, 2], jacobian(x[6], u[6]))
    # one input for many states
    np.testing.assert_array_equal(euler_rates(x, u[0])[5], euler_rates(x[5], u[0]))


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((2, 7))])
def test_bad_state_shape_raises(bad):
    with pytest.raises(ValueError, match=r"x has shape"):
        euler_rates(bad, np.zeros(3))


def test_bad_input_shape_raises():
    with pytest.raises(ValueError, match=r"u has shape"):
        jacobian(np.zeros(6), np.zeros(2))


def test_jacobian_equals_central_finite_differences():
    x, u = random_states(50, seed=3)
    h = 1e-6
    J = jacobian(x, u)
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = h
        fd = (euler_rates(x + dx, u) - euler_rates(x - dx, u)) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], fd, rtol=1e-6, atol=1e-8, err_msg=f"column {i}")


def test_symbolic_jacobian_equals_analytic():
    import sympy as sp

    f, J, syms = symbolic_jacobian()
    assert f.shape == (6, 1) and J.shape == (6, 6)
    f_num = sp.lambdify(syms, f, "numpy")
    J_num = sp.lambdify(syms, J, "numpy")
    x, u = random_states(10, seed=4)
    for xi, ui in zip(x, u):
        np.testing.assert_allclose(np.array(J_num(*xi, *ui), dtype=float), jacobian(xi, ui),
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.array(f_num(*xi, *ui), dtype=float)[:, 0], euler_rates(xi, ui),
                                   rtol=1e-12, atol=1e-14)


def test_symbolic_structure_of_the_corrections():
    """d(psi_dot)/d(theta) is non-zero, d(psi_dot)/d(b_p) is zero, and F11 involves q_m, not p_m."""
    import sympy as sp

    _, J, (phi, theta, psi, bp, bq, br, pm, qm, rm) = symbolic_jacobian()
    assert sp.simplify(J[2, 3]) == 0
    assert sp.simplify(J[2, 1]) != 0
    assert pm not in J[0, 0].free_symbols and qm in J[0, 0].free_symbols


def test_paper_jacobian_differs_exactly_in_documented_elements():
    x, u = random_states(50, seed=5)
    diff = np.abs(paper_jacobian(x, u) - jacobian(x, u)) > 1e-12
    documented = np.zeros((6, 6), dtype=bool)
    documented[tuple(np.array(PAPER_JACOBIAN_ERRORS).T)] = True
    # every documented element differs at (almost) every generic state, no other ever does
    assert not diff[:, ~documented].any()
    assert diff[:, documented].mean() > 0.95


def test_paper_jacobian_with_p_equal_q_only_misplaces_F34():
    """With p_m = q_m the q_c typo vanishes; what is left is the F32 -> F34 misplacement."""
    x, u = random_states(20, seed=6)
    u[:, 0] = u[:, 1]
    Jp, J = paper_jacobian(x, u), jacobian(x, u)
    np.testing.assert_allclose(Jp[:, 2, 3], J[:, 2, 1], rtol=1e-14)
    Jp[:, 2, 1], Jp[:, 2, 3] = J[:, 2, 1], 0.0
    np.testing.assert_allclose(Jp, J, rtol=1e-14, atol=1e-15)
