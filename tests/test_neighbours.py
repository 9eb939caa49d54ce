"""Bucket-sort neighbour search against the brute-force oracle, analytic counts and invariants."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from _oracles import brute_force_neighbours
from hypothesis import given, settings
from hypothesis import strategies as st

from fenics_sph._numba_cache import set_parallel_min
from fenics_sph.sph.neighbours import (
    NeighbourList,
    NeighbourMode,
    NeighbourSearch,
    build_neighbours,
    spatial_order,
)

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

MODES = [NeighbourMode.GATHER, NeighbourMode.SYMMETRIC]


def pairs(nl: NeighbourList) -> np.ndarray:
    """(n_pairs, 2) int64 (i, j) pairs sorted lexicographically."""
    rows = np.repeat(np.arange(nl.n_query), nl.counts())
    cols = nl.indices[: nl.n_pairs].astype(np.int64)
    order = np.lexsort((cols, rows))
    return np.stack([rows[order], cols[order]], axis=1)


def assert_same(nl: NeighbourList, ref: NeighbourList) -> None:
    assert nl.mode == ref.mode
    assert nl.offsets.dtype == np.int64 and nl.indices.dtype == np.int32
    assert nl.n_query == ref.n_query
    np.testing.assert_array_equal(nl.offsets, ref.offsets)
    np.testing.assert_array_equal(pairs(nl), pairs(ref))


def cloud(rng: np.random.Generator, n: int, dim: int, spread: float = 2.0):
    """n random points in the unit box with h varying by ``spread`` about ~25 neighbours."""
    x = rng.random((n, dim))
    h0 = 0.5 * (25.0 / n) ** (1.0 / dim)
    h = h0 * np.exp(rng.uniform(-0.5, 0.5, n) * np.log(spread))
    return x, h


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_random_cloud_matches_oracle(dim, mode):
    rng = np.random.default_rng(10 + dim)
    x, h = cloud(rng, 600, dim)
    nl = build_neighbours(x, h, support=2.0, mode=mode)
    ref = brute_force_neighbours(x, h, 2.0, mode)
    assert ref.n_pairs > 600 * 10
    assert_same(nl, ref)
    assert nl.indices.shape == (ref.n_pairs,)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_lattice_on_cell_faces_and_exact_radius(dim, mode):
    # Spacing a = r / 2 and a = r with r = support * h = 1 exactly: many pairs sit at exactly the
    # radius (excluded by the strict <) and every particle on a face of the thin x cells (r / 4).
    for spacing in (0.5, 1.0, 0.25):
        m = {1: 40, 2: 14, 3: 10}[dim]
        g = np.arange(m) * spacing
        x = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
        h = np.full(x.shape[0], 0.5)
        nl = build_neighbours(x, h, support=2.0, mode=mode)
        assert_same(nl, brute_force_neighbours(x, h, 2.0, mode))
        # Integer vectors v with 0 < |v| < 1 / spacing; interior points have all of them.
        k = round(1.0 / spacing)
        v = np.stack(np.meshgrid(*([np.arange(-k, k + 1)] * dim), indexing="ij"), axis=-1).reshape(
            -1, dim
        )
        expected = int(np.count_nonzero((0 < (v**2).sum(1)) & ((v**2).sum(1) < k * k)))
        interior = np.all((x > k * spacing - 1e-9) & (x < (m - 1 - k) * spacing + 1e-9), axis=1)
        assert interior.any()
        np.testing.assert_array_equal(nl.counts()[interior], expected)


def test_lattice_counts_3d_analytic():
    # Spacing r / 2 in 3D: |v|^2 in {1, 2, 3} -> 6 + 12 + 8 = 26 neighbours; the 6 at |v| = 2 are
    # exactly at the radius and excluded.
    g = np.arange(7) * 0.5
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    nl = build_neighbours(x, np.full(x.shape[0], 0.5), support=2.0)
    centre = int(np.flatnonzero(np.all(x == 1.5, axis=1))[0])
    assert nl.counts()[centre] == 26


@pytest.mark.parametrize("mode", MODES)
def test_coincident_particles(mode):
    rng = np.random.default_rng(3)
    base, h = cloud(rng, 100, 2)
    x = np.concatenate([base, base, base[:30]])
    h = np.concatenate([h, h, h[:30]])
    nl = build_neighbours(x, h, support=2.0, mode=mode)
    assert_same(nl, brute_force_neighbours(x, h, 2.0, mode))
    # Particle 0 has its two copies (100 and 200) as neighbours, never itself.
    row = nl.indices[nl.offsets[0] : nl.offsets[1]]
    assert 100 in row and 200 in row and 0 not in row
    # All particles at one point: each sees the other n - 1.
    same = build_neighbours(np.zeros((9, 3)), np.ones(9), support=2.0, mode=mode)
    np.testing.assert_array_equal(same.counts(), 8)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_ghosts_n_query(dim, mode):
    rng = np.random.default_rng(5)
    x, h = cloud(rng, 500, dim)
    nl = build_neighbours(x, h, support=2.0, mode=mode, n_query=321)
    ref = brute_force_neighbours(x, h, 2.0, mode, n_query=321)
    assert nl.n_query == 321
    assert_same(nl, ref)
    assert nl.indices.max() >= 321  # ghosts do appear as neighbours


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_symmetric_mode_is_symmetric(dim):
    rng = np.random.default_rng(7)
    x, h = cloud(rng, 500, dim, spread=4.0)
    p = pairs(build_neighbours(x, h, support=2.0, mode=NeighbourMode.SYMMETRIC))
    flipped = p[:, ::-1]
    flipped = flipped[np.lexsort((flipped[:, 1], flipped[:, 0]))]
    np.testing.assert_array_equal(p, flipped)
    # The gather lists of such an h are not symmetric: the test above can tell the difference.
    g = pairs(build_neighbours(x, h, support=2.0, mode=NeighbourMode.GATHER))
    gf = g[:, ::-1]
    assert not np.array_equal(g, gf[np.lexsort((gf[:, 1], gf[:, 0]))])


@pytest.mark.parametrize("mode", MODES)
def test_sparse_huge_box(mode):
    # Two clusters 1e8 apart: the cell cap keeps the grid small, results stay exact.
    rng = np.random.default_rng(11)
    a, ha = cloud(rng, 200, 3)
    x = np.concatenate([a, a + 1.0e8])
    h = np.concatenate([ha, ha])
    nl = build_neighbours(x, h, support=2.0, mode=mode)
    assert_same(nl, brute_force_neighbours(x, h, 2.0, mode))
    one_d = build_neighbours(np.array([0.0, 0.5, 1e12, 1e12 + 0.5]), np.ones(4), support=1.0)
    np.testing.assert_array_equal(one_d.indices, [1, 0, 3, 2])


@pytest.mark.parametrize("mode", MODES)
def test_overflow_grows_and_refills(mode):
    rng = np.random.default_rng(13)
    x, h = cloud(rng, 800, 3)
    search = NeighbourSearch(3, support=2.0, mode=mode, capacity=10)
    nl = search.build(x, h)
    assert search.n_refills == 1
    assert_same(nl, brute_force_neighbours(x, h, 2.0, mode))
    assert search.capacity >= 1.3 * nl.n_pairs - 1
    # A denser cloud overflows the regions sized from the last counts: refill again.
    x2 = 0.7 * x
    nl2 = search.build(x2, h)
    assert search.n_refills == 2
    assert_same(nl2, brute_force_neighbours(x2, h, 2.0, mode))
    # A small motion fits the kept capacity: one pass, no refill, same lists as a fresh build.
    x3 = x2 + rng.normal(scale=1e-3, size=x2.shape)
    nl3 = search.build(x3, h, n_query=None)
    assert search.n_refills == 2 and search.n_builds == 3
    assert nl3.indices.shape[0] == search.capacity > nl3.n_pairs
    fresh = build_neighbours(x3, h, support=2.0, mode=mode)
    np.testing.assert_array_equal(nl3.offsets, fresh.offsets)
    np.testing.assert_array_equal(nl3.indices[: nl3.n_pairs], fresh.indices)  # same row order


def test_search_n_query_change():
    rng = np.random.default_rng(17)
    x, h = cloud(rng, 400, 2)
    search = NeighbourSearch(2, support=2.0)
    search.build(x, h, n_query=400)
    for nq in (250, 250, 400):
        nl = search.build(x, h, n_query=nq)
        assert_same(nl, brute_force_neighbours(x, h, 2.0, NeighbourMode.GATHER, n_query=nq))


@pytest.mark.parametrize("mode", MODES)
def test_skin_lists_and_reuse(mode):
    rng = np.random.default_rng(19)
    x, h = cloud(rng, 600, 3)
    skin = 0.02
    search = NeighbourSearch(3, support=2.0, mode=mode, skin=skin)
    nl = search.build(x, h)
    # The list radius is support * h + skin (the same floating-point operations).
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    if mode == NeighbourMode.GATHER:
        inside = d < 2.0 * h[:, None] + skin
    else:
        inside = d < 2.0 * 0.5 * (h[:, None] + h[None, :]) + skin
    np.fill_diagonal(inside, False)
    rows, cols = np.nonzero(inside)
    np.testing.assert_array_equal(pairs(nl), np.stack([rows, cols], axis=1))
    assert not search.needs_rebuild(x, h)
    kept = {tuple(p) for p in pairs(nl)}
    # Move every particle by just under skin / 2 in a random direction: lists still valid.
    u = rng.normal(size=x.shape)
    u /= np.linalg.norm(u, axis=1)[:, None]
    x1 = x + 0.49 * skin * u
    assert not search.needs_rebuild(x1, h)
    now = brute_force_neighbours(x1, h, 2.0, mode)
    missing = {tuple(p) for p in pairs(now)} - kept
    assert not missing
    # Past skin / 2, or h grown by more than the skin covers, the search asks for a rebuild.
    assert search.needs_rebuild(x + 0.51 * skin * u, h)
    # Growth of h: support * dh + 2 * displacement <= skin keeps the lists valid.
    assert not search.needs_rebuild(x, h + 0.99 * skin / 2.0)
    assert search.needs_rebuild(x, h + 1.01 * skin / 2.0)
    assert not search.needs_rebuild(x + 0.25 * skin * u, h + 0.49 * skin / 2.0)
    assert search.needs_rebuild(x + 0.26 * skin * u, h + 0.49 * skin / 2.0)
    grown = brute_force_neighbours(x + 0.25 * skin * u, h + 0.49 * skin / 2.0, 2.0, mode)
    assert not {tuple(p) for p in pairs(grown)} - kept
    assert grown.n_pairs > now.n_pairs  # the growth did add pairs, all of them in the list
    assert not search.needs_rebuild(x, 0.9 * h)  # shrinking h never invalidates
    assert search.needs_rebuild(x[:-1], h[:-1])
    x_nan = x.copy()
    x_nan[5, 1] = np.nan
    assert search.needs_rebuild(x_nan, h)


def test_needs_rebuild_without_skin():
    x = np.random.default_rng(0).random((50, 2))
    search = NeighbourSearch(2, support=2.0)
    assert search.needs_rebuild(x, 0.1)
    search.build(x, 0.1)
    assert not search.needs_rebuild(x.copy(), 0.1)
    x[3, 0] += 1e-12
    assert search.needs_rebuild(x, 0.1)


def test_bad_input():
    x = np.random.default_rng(1).random((20, 3))
    h = np.full(20, 0.1)
    x_nan = x.copy()
    x_nan[7, 2] = np.nan
    with pytest.raises(ValueError, match="particle 7 has non-finite x"):
        build_neighbours(x_nan, h, support=2.0)
    x_inf = x.copy()
    x_inf[11, 0] = np.inf
    with pytest.raises(ValueError, match="particle 11"):
        NeighbourSearch(3, support=2.0).build(x_inf, h)
    h_bad = h.copy()
    h_bad[3] = 0.0
    with pytest.raises(ValueError, match=r"particle 3 has h = 0\.0"):
        build_neighbours(x, h_bad, support=2.0)
    h_bad[3] = -1.0
    with pytest.raises(ValueError, match=r"particle 3 has h = -1\.0"):
        build_neighbours(x, h_bad, support=2.0)
    with pytest.raises(ValueError, match=r"h must have shape \(20,\)"):
        build_neighbours(x, h[:-1], support=2.0)
    with pytest.raises(ValueError, match="x must have shape"):
        build_neighbours(np.zeros((5, 4)), np.ones(5), support=2.0)
    with pytest.raises(ValueError, match="n_query must be in"):
        build_neighbours(x, h, support=2.0, n_query=21)
    with pytest.raises(ValueError, match="support must be"):
        build_neighbours(x, h, support=0.0)
    with pytest.raises(ValueError, match="skin must be"):
        build_neighbours(x, h, support=2.0, skin=-1.0)
    with pytest.raises(ValueError, match="dimension 3, the search was made for 2"):
        NeighbourSearch(2, support=2.0).build(x, h)
    with pytest.raises(ValueError, match="headroom"):
        NeighbourSearch(3, support=2.0, headroom=0.5)
    with pytest.raises(ValueError, match="dim must be"):
        NeighbourSearch(4, support=2.0)
    with pytest.raises(ValueError, match="cell_size"):
        spatial_order(x, 0.0)


def test_empty_and_1d_vector_input():
    nl = build_neighbours(np.empty((0, 2)), np.empty(0), support=2.0)
    assert nl.n_query == 0 and nl.n_pairs == 0 and nl.offsets.tolist() == [0]
    x = np.array([0.0, 0.3, 0.6, 5.0])
    nl = build_neighbours(x, 0.2, support=2.0, n_query=0)
    assert nl.offsets.tolist() == [0]
    nl = build_neighbours(x, 0.2, support=2.0)
    assert nl.counts().tolist() == [1, 2, 1, 0]


def test_spatial_order_morton():
    # Cell centres of a 4 x 4 grid, given in row-major order: the Z curve visits 2 x 2 blocks.
    c = np.arange(4) + 0.5
    x = np.stack(np.meshgrid(c, c, indexing="xy"), axis=-1).reshape(-1, 2)
    perm = spatial_order(x, 1.0)
    cells = x[perm].astype(int)
    expected = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (3, 0), (2, 1), (3, 1)]
    assert [tuple(p) for p in cells[:8]] == expected
    assert [tuple(p) for p in cells[8:12]] == [(0, 2), (1, 2), (0, 3), (1, 3)]


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_spatial_order_locality(dim):
    rng = np.random.default_rng(23)
    x, h = cloud(rng, 3000, dim)
    perm = spatial_order(x, 2.0 * h.max())
    np.testing.assert_array_equal(np.sort(perm), np.arange(3000))
    nl = build_neighbours(x, h, support=2.0)
    gap_random = np.median(np.abs(np.diff(pairs(nl), axis=1)))
    xs, hs = x[perm], h[perm]
    gap_sorted = np.median(np.abs(np.diff(pairs(build_neighbours(xs, hs, support=2.0)), axis=1)))
    # Random order: half the neighbours are more than ~n/3.4 apart in memory. Morton order keeps
    # half of them within a few neighbourhoods' worth of particles (its long jumps are rare).
    mean_count = nl.n_pairs / 3000
    assert gap_random > 700
    assert gap_sorted < 4.0 * mean_count


@settings(max_examples=40, deadline=None)
@given(
    dim=st.integers(1, 3),
    mode=st.sampled_from(MODES),
    data=st.data(),
)
def test_ties_on_a_grid_match_oracle(dim, mode, data):
    # Coordinates and h on a binary grid: distances hit radii and cell faces exactly.
    n = data.draw(st.integers(1, 60))
    ints = data.draw(st.lists(st.integers(-8, 8), min_size=n * dim, max_size=n * dim))
    x = np.array(ints, dtype=np.float64).reshape(n, dim) * 0.25
    h = np.array(data.draw(st.lists(st.sampled_from([0.125, 0.25, 0.5, 0.75]), min_size=n,
                                    max_size=n)))  # fmt: skip
    nq = data.draw(st.integers(0, n))
    nl = build_neighbours(x, h, support=2.0, mode=mode, n_query=nq)
    assert_same(nl, brute_force_neighbours(x, h, 2.0, mode, n_query=nq))


@pytest.mark.parametrize("mode", MODES)
def test_same_lists_on_any_thread_count(mode):
    rng = np.random.default_rng(29)
    x, h = cloud(rng, 3000, 3)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = build_neighbours(x, h, support=2.0, mode=mode)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        set_parallel_min(0)  # the parallel variants, however small the cloud
        many = build_neighbours(x, h, support=2.0, mode=mode)
    finally:
        numba.set_num_threads(before)
        set_parallel_min(None)
    np.testing.assert_array_equal(one.offsets, many.offsets)
    np.testing.assert_array_equal(one.indices, many.indices)
    assert one.n_pairs > 3000 * 10


def test_cell_cap_enlarges_the_long_axis_only():
    from fenics_sph.sph.neighbours import _cell_shape

    lo = np.zeros(3)
    hi = np.array([1.0e8, 1.0, 1.0])
    cs, nc = _cell_shape(lo, hi, 3, np.array([0.025, 0.1, 0.1]), 10_000)
    assert int(np.prod(nc)) <= 10_000
    np.testing.assert_array_equal(nc[1:], [11, 11])  # across stays one radius per cell
    np.testing.assert_array_equal(cs[1:], [0.1, 0.1])
    # A box too large for int64 cell counts still gets a grid within the cap.
    cs, nc = _cell_shape(lo, np.full(3, 1e300), 3, np.full(3, 1e-3), 1024)
    assert int(np.prod(nc)) <= 1024
