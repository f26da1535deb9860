import numpy as np
import pytest

from insthermal._textbook import ols_textbook
from insthermal.rbf import RBFNetwork, gaussian_design, ols_forward_select


def _problem(rng, n=300, m=40, noise=0.01):
    x = np.sort(rng.uniform(-1, 1, n))
    y = np.sin(2.5 * x) + 0.3 * x**2 + noise * rng.standard_normal(n)
    cand = x[np.linspace(0, n - 1, m).astype(int)][:, None]
    P = gaussian_design(x[:, None], cand, np.full(m, 0.25))
    return x, y, P


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ols_matches_textbook_order_and_weights(seed):
    rng = np.random.default_rng(seed)
    x, y, P = _problem(rng)
    forced = np.ones((x.size, 1))
    sel, err, th = ols_forward_select(P, y, 1e-4, 8, forced=forced)
    sel_t, err_t, th_t = ols_textbook(P, y, 1e-4, 8, forced=forced)
    assert sel.size >= 3
    np.testing.assert_array_equal(sel, sel_t)
    # ratios sum to ≤ 1; the textbook's classical Gram–Schmidt loses ~1e-11 on the last, tiny terms
    np.testing.assert_allclose(err, err_t, rtol=0, atol=1e-9)
    # weights of nearly collinear Gaussians are ill-conditioned; the fitted outputs are not
    D = np.column_stack([forced, P[:, sel]])
    np.testing.assert_allclose(D @ th, D @ th_t, rtol=0, atol=1e-8)


def test_ols_weights_equal_direct_least_squares(rng):
    x, y, P = _problem(rng)
    forced = np.column_stack([np.ones(x.size), x])
    sel, err, th = ols_forward_select(P, y, 1e-5, 10, forced=forced)
    D = np.column_stack([forced, P[:, sel]])
    th_ls = np.linalg.lstsq(D, y, rcond=None)[0]
    np.testing.assert_allclose(th, th_ls, rtol=1e-8, atol=1e-9)
    # the error reduction ratios add up to the explained fraction of dᵀd
    r = y - D @ th
    np.testing.assert_allclose(1 - err.sum(), (r @ r) / (y @ y), rtol=1e-8)


def test_ols_stop_rule_and_cap(rng):
    x, y, P = _problem(rng, noise=0.0)
    sel_loose, err_loose, _ = ols_forward_select(P, y, 1e-2, 50, forced=np.ones((x.size, 1)))
    assert 1 - err_loose.sum() < 1e-2
    assert 1 - err_loose[:-1].sum() >= 1e-2  # stopped at the first term that met ρ
    sel_cap, _, _ = ols_forward_select(P, y, 1e-12, 3, forced=np.ones((x.size, 1)))
    assert sel_cap.size == 3


def test_uniform_recovers_exact_network(rng):
    x = np.linspace(-1, 1, 400)
    c = np.linspace(-1, 1, 4)[:, None]
    w_true = np.array([0.7, -1.2, 0.4, 0.9])
    y = 0.25 + gaussian_design(x[:, None], c, np.full(4, 2 / 3)) @ w_true
    net = RBFNetwork("uniform", n_centers=4).fit(x, y)
    np.testing.assert_allclose(net.centers_[:, 0], c[:, 0], atol=1e-15)
    np.testing.assert_allclose(net.weights_, w_true, rtol=1e-8)
    assert net.bias_ == pytest.approx(0.25, abs=1e-9)
    np.testing.assert_allclose(net.predict(x), y, atol=1e-10)


def test_affine_tail_extrapolates_linearly():
    x = np.linspace(-1, 1, 200)
    y = 0.5 * x + 0.05 * np.sin(3 * x)
    plain = RBFNetwork(n_centers=4).fit(x, y)
    tail = RBFNetwork(n_centers=4, affine=True).fit(x, y)
    far = np.array([8.0, 9.0])
    # a Gaussian network decays to w0 far away; with the tail it keeps the slope
    assert plain.predict(far) == pytest.approx([plain.bias_] * 2, abs=1e-6)
    assert np.diff(tail.predict(far))[0] == pytest.approx(tail.affine_[0], rel=1e-6)
    assert tail.affine_[0] == pytest.approx(0.5, abs=0.15)


def test_groups_give_one_offset_per_run():
    x = np.linspace(-1, 1, 300)
    shape = gaussian_design(x[:, None], np.linspace(-1, 1, 4)[:, None], np.full(4, 2 / 3)) @ [1, -2, 0.5, 1]
    xs = np.r_[x, x[50:250]]
    ys = np.r_[shape + 1.0, shape[50:250] - 2.0]
    groups = np.r_[np.zeros(300, int), np.ones(200, int)]
    net = RBFNetwork(n_centers=4).fit(xs, ys, groups=groups)
    np.testing.assert_allclose(net.predict(xs, groups=groups), ys, atol=1e-9)
    assert net.group_offsets_[0] - net.group_offsets_[1] == pytest.approx(3.0, abs=1e-9)
    assert net.bias_ == pytest.approx((300 * 1.0 + 200 * -2.0) / 500, abs=1e-9)


def test_rbf_bad_input():
    with pytest.raises(ValueError, match="fewer than"):
        RBFNetwork(n_centers=4).fit([0.0, 0.5, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="constant"):
        RBFNetwork(n_centers=2).fit(np.zeros(10), np.arange(10.0))
    with pytest.raises(ValueError, match="non-finite"):
        RBFNetwork().fit([0, 1, np.nan, 3, 4, 5], np.arange(6.0))
    with pytest.raises(ValueError, match="method"):
        RBFNetwork(method="kmeans").fit(np.arange(10.0), np.arange(10.0))
    with pytest.raises(RuntimeError, match="not fitted"):
        RBFNetwork().predict([0.0])
