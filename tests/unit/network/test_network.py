"""Network builders: counts, coordination, periodicity, and the packing builder against brute force."""

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.network import cubic_lattice, from_packing, make_network


def _pairs(net):
    return {tuple(sorted(p)) for p in zip(net.bead_a.tolist(), net.bead_b.tolist())}


@pytest.mark.parametrize("L", [3, 4, 7])
def test_cubic_lattice_counts(L):
    net = cubic_lattice(L)
    assert net.n_bridges == 3 * L ** 3
    assert net.n_beads == L ** 3
    assert np.all(net.bridges_per_bead == 6)
    assert np.all(net.neighbour_counts() == 10)
    assert net.mean_coordination() == 10.0
    assert len(_pairs(net)) == net.n_bridges          # no duplicate bonds
    assert np.all(np.diff(net.bead_a) >= 0)            # sorted by first bead


def test_cubic_lattice_is_periodic_nearest_neighbour_graph():
    L = 4
    net = cubic_lattice(L)
    idx = np.arange(L ** 3)
    x, y, z = idx // (L * L), (idx // L) % L, idx % L
    for a, b in zip(net.bead_a, net.bead_b):
        d = np.array([x[a] - x[b], y[a] - y[b], z[a] - z[b]])
        d = (d + L // 2) % L - L // 2                  # minimum image
        assert np.abs(d).sum() == 1


def test_cubic_lattice_rejects_small_L():
    for L in (0, 2, 2.5, -3):
        with pytest.raises(DomainError, match="L"):
            cubic_lattice(L)


def test_bead_ranges_and_permutation_are_consistent():
    rng = np.random.default_rng(3)
    a = rng.integers(0, 30, 200)
    b = (a + rng.integers(1, 30, 200)) % 30
    S = rng.random(200)
    net = make_network(a, b, 30, S=S, xi=1.0)
    for m in range(30):
        assert np.all(net.bead_a[net.a_ptr[m]:net.a_ptr[m + 1]] == m)
        assert np.all(net.bead_b[net.b_perm[net.b_ptr[m]:net.b_ptr[m + 1]]] == m)
    assert np.array_equal(np.sort(net.b_perm), np.arange(200))
    # gaps travel with their bridges through the sort
    order = np.argsort(a, kind="stable")
    assert np.array_equal(net.S, S[order])
    assert np.array_equal(net.bead_b, b[order])


def test_bond_list_matches_neighbour_counts():
    net = cubic_lattice(3)
    i, j, c = net.bond_list()
    deg = np.bincount(i, minlength=net.n_bridges) + np.bincount(j, minlength=net.n_bridges)
    assert np.array_equal(deg, net.neighbour_counts())
    assert np.all(c == 1.0)


def test_make_network_rejects_bad_input():
    with pytest.raises(DomainError, match="itself"):
        make_network([0, 1], [0, 2], 3)
    with pytest.raises(DomainError, match="outside"):
        make_network([0], [5], 3)
    with pytest.raises(DomainError, match="S"):
        make_network([0], [1], 2, S=-0.1)
    with pytest.raises(DomainError, match="xi"):
        make_network([0], [1], 2, xi=0.0)


def test_from_packing_reproduces_the_cubic_lattice():
    L = 4
    g = np.arange(L) * 2.0 + 1.0
    X = np.array([[x, y, z] for x in g for y in g for z in g])
    net = from_packing(X, np.ones(len(X)), (2.0 * L,) * 3, periodic=(True, True, True), cutoff=1e-9)
    assert _pairs(net) == _pairs(cubic_lattice(L))
    assert np.all(net.S == 0.0) and np.all(net.xi == 1.0)


def _brute_force(X, R, box, per, cut):
    out = {}
    for i in range(len(X)):
        for j in range(i + 1, len(X)):
            d = X[j] - X[i]
            for k in range(3):
                if per[k]:
                    d[k] -= box[k] * np.round(d[k] / box[k])
            gap = np.linalg.norm(d) - R[i] - R[j]
            if gap <= cut:
                out[(i, j)] = (max(gap, 0.0), 2 * R[i] * R[j] / (R[i] + R[j]))
    return out


def test_from_packing_matches_brute_force_polydisperse():
    rng = np.random.default_rng(7)
    box = np.array([12.0, 12.0, 9.0])
    X = rng.random((300, 3)) * box
    R = rng.uniform(0.8, 1.0, 300)
    per = (True, True, False)
    cut = 0.15
    net = from_packing(X, R, box, periodic=per, cutoff=cut)
    ref = _brute_force(X, R, box, per, cut)
    got = {(int(a), int(b)): (s, x) for a, b, s, x in zip(net.bead_a, net.bead_b, net.S, net.xi)}
    got = {tuple(sorted(k)): v for k, v in got.items()}
    assert set(got) == set(ref)
    for k, (s, x) in ref.items():
        assert got[k][0] == pytest.approx(s, abs=1e-12)
        assert got[k][1] == pytest.approx(x, rel=1e-14)


def test_from_packing_callable_cutoff_and_validation():
    X = np.array([[1.0, 1.0, 1.0], [3.1, 1.0, 1.0], [5.5, 1.0, 1.0]])
    R = np.ones(3)
    net = from_packing(X, R, (20.0, 20.0, 20.0), periodic=(False,) * 3, cutoff=lambda xi: 0.2 * xi)
    assert _pairs(net) == {(0, 1)}
    assert net.S[0] == pytest.approx(0.1)
    with pytest.raises(DomainError):
        from_packing(X, -R, (20.0,) * 3)
    with pytest.raises(DomainError):
        from_packing(X[:, :2], R, (20.0,) * 3)


def _laplacian(net):
    i, j, c = net.bond_list()
    n = net.n_bridges
    A = np.zeros((n, n))
    A[i, j] = c
    A[j, i] = c
    return np.diag(A.sum(1)) - A


@pytest.mark.parametrize("which", ["lattice", "packing"])
def test_spectral_weight_bounds_the_transport_operator(which):
    # rho(L K) <= max_i w_i k_i for any k >= 0 (docs: integrators' stiffness bound), with
    # equality on the lattice for uniform k (its top Laplacian eigenvalue is 12 C)
    if which == "lattice":
        net = cubic_lattice(4, conductance=0.7)
    else:
        rng = np.random.default_rng(3)
        box = np.array([8.0, 8.0, 6.0])
        net = from_packing(rng.random((90, 3)) * box, rng.uniform(0.8, 1.0, 90), box,
                           cutoff=0.4, conductance=rng.uniform(0.5, 2.0, 90))
    Lap = _laplacian(net)
    w = net.spectral_weight()
    k = np.random.default_rng(5).uniform(0.1, 3.0, net.n_bridges)
    sk = np.sqrt(k)
    rho = np.linalg.eigvalsh(sk[:, None] * Lap * sk[None, :]).max()
    assert rho <= (w * k).max() * (1 + 1e-12)
    assert (w * k).max() <= 2 * (net.degree() * k).max() + 1e-12     # never worse than Gershgorin
    if which == "lattice":
        assert np.linalg.eigvalsh(Lap).max() == pytest.approx(12 * 0.7, rel=1e-12)
        np.testing.assert_allclose(w, 12 * 0.7)
