"""The assignment studies' building blocks against independent computations."""

import numpy as np
import pytest

from studies.assignment_crossing import min_separation, run_seed, segments_cross
from studies.fig14_assignment import X_D, closed_loop_matrix, crossings, trajectories


def test_trajectories_match_eigen_solution():
    # e' = -K M e with M = L + A0 symmetric: e(t) = V exp(-K Lambda t) V^T e0
    m = closed_loop_matrix(3)
    lam, v = np.linalg.eigh(m)
    assert np.allclose(sorted(lam), [1.0, 4.0, 4.0])  # complete graph K3 plus a0 = 1
    t = np.linspace(0, 5, 26)
    x0 = np.array([8.0, 0.0, 3.0])
    x, u = trajectories(x0, X_D, t, gain=0.5)
    e_ref = np.array([v @ (np.exp(-0.5 * lam * s) * (v.T @ (x0 - X_D))) for s in t])
    assert np.allclose(x - X_D, e_ref, atol=1e-10)
    assert np.allclose(u[0], -0.5 * m @ (x0 - X_D))


def test_crossings_counter():
    t = np.linspace(0, 1, 11)
    x = np.stack([1 - t, t], axis=1)  # swap places: one crossing
    assert crossings(x) == 1
    assert crossings(np.stack([t, t + 1], axis=1)) == 0


def test_min_separation_against_sampling_and_capt_bound():
    rng = np.random.default_rng(0)
    p, g = rng.random((5, 2)), rng.random((5, 2))
    ts = np.linspace(0, 1, 20001)
    iu = np.triu_indices(5, 1)

    def gap(s):
        x = (1 - s) * p + s * g
        return np.linalg.norm(x[:, None] - x[None], axis=-1)[iu].min()

    sampled = min(gap(s) for s in ts[::50])
    assert min_separation(p, g) <= sampled + 1e-12
    assert min_separation(p, g) == pytest.approx(sampled, abs=1e-3)
    for seed in range(5):
        res, _ = run_seed(seed)
        assert res["squared (CAPT)"]["ratio"] >= 1 - 1e-12  # Turpin et al. 2014 bound
        assert res["euclidean"]["crossings"] == 0  # uncrossing argument


def test_segments_cross():
    assert segments_cross((0, 0), (1, 1), (0, 1), (1, 0))
    assert not segments_cross((0, 0), (1, 0), (0, 1), (1, 1))
