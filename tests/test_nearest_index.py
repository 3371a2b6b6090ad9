"""The planner's k-d tree (`_core/nn.hpp`) answers as the brute-force scans it replaced:
the nearest point (first by index on a tie) and the k nearest within a radius, sorted by
(distance, index), with filtered-out points skipped; and its binding checks its arguments."""

import numpy as np
import pytest

from regrasp import _lazyprm
from regrasp.errors import InvalidArgumentError


def _brute(points, queries, k, radius, keep):
    nearest, knn = [], []
    for q in queries:
        d = np.sqrt(((points - q) ** 2).sum(axis=1))
        ids = [i for i in range(len(points)) if keep[i]]
        nearest.append(min(ids, key=lambda i: (d[i] ** 2, i)) if ids else -1)
        near = sorted((d[i], i) for i in ids if d[i] <= radius)[:k]
        row = [i for _, i in near] + [-1] * (k - len(near))
        knn.append(row)
    return np.array(nearest), np.array(knn).reshape(len(queries), k)


@pytest.mark.parametrize("dim,n", [(1, 5), (3, 200), (7, 1500), (8, 40)])
def test_matches_brute_force(dim, n):
    rng = np.random.default_rng(dim * 1000 + n)
    points = rng.uniform(-2.0, 2.0, (n, dim))
    queries = np.vstack([rng.uniform(-2.5, 2.5, (60, dim)), points[:10]])
    keep = rng.uniform(size=n) > 0.3
    got = _lazyprm.nearest_neighbours(points, queries, 12, 1.5, keep)
    want = _brute(points, queries, 12, 1.5, keep)
    assert np.array_equal(got[0], want[0])
    assert np.array_equal(got[1], want[1])


def test_ties_and_duplicates_go_to_the_first_index():
    # a lattice with repeated points: every distance ties many times over
    grid = np.array([[x, y] for x in range(6) for y in range(6)], dtype=float)
    points = np.vstack([grid, grid, grid[:7]])
    queries = np.vstack([grid + 0.5, grid, [[2.5, 2.5]]])
    keep = np.ones(len(points), dtype=bool)
    got = _lazyprm.nearest_neighbours(points, queries, 9, 2.0, keep)
    want = _brute(points, queries, 9, 2.0, keep)
    assert np.array_equal(got[0], want[0])
    assert np.array_equal(got[1], want[1])


def test_nothing_kept_or_nothing_near():
    points = np.zeros((30, 3))
    got = _lazyprm.nearest_neighbours(points, np.ones((2, 3)), 4, 0.5, np.zeros(30, dtype=bool))
    assert got[0].tolist() == [-1, -1]
    assert (got[1] == -1).all()
    got = _lazyprm.nearest_neighbours(points, np.ones((2, 3)), 4, 0.5)
    assert got[0].tolist() == [0, 0] and (got[1] == -1).all()  # nearest, but none within the radius


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 2)), k=1, radius=1.0),
        dict(points=np.zeros(4), queries=np.zeros((2, 1)), k=1, radius=1.0),
        dict(points=np.full((4, 3), np.nan), queries=np.zeros((2, 3)), k=1, radius=1.0),
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 3)), k=-1, radius=1.0),
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 3)), k=1.5, radius=1.0),
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 3)), k=1, radius=-1.0),
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 3)), k=1, radius=1.0, keep=np.ones(3, dtype=bool)),
        dict(points=np.zeros((4, 3)), queries=np.zeros((2, 3)), k=1, radius=1.0, keep=np.ones(4)),
    ],
)
def test_bad_arguments_raise(kwargs):
    with pytest.raises(InvalidArgumentError):
        _lazyprm.nearest_neighbours(**kwargs)
