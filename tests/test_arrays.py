"""The private array helpers against NumPy's own operations."""

from __future__ import annotations

import numpy as np
import pytest

from fenics_sph._arrays import add_rows

pytestmark = pytest.mark.comm_free


@pytest.mark.parametrize("shape", [(7,), (7, 3), (7, 1)])
@pytest.mark.parametrize("m", [0, 1, 50])
def test_add_rows_is_numpys_add_at(shape, m):
    """Repeated rows summed, any column count, an empty index (a rank without facets)."""
    rng = np.random.default_rng(m + len(shape))
    out = rng.random(shape)
    want = out.copy()
    idx = rng.integers(0, shape[0], m)
    vals = rng.random((m, *shape[1:]))
    np.add.at(want, idx, vals)
    add_rows(out, idx, vals)
    np.testing.assert_allclose(out, want, rtol=1e-14, atol=1e-14)
