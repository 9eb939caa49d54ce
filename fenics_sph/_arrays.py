"""Array helpers shared by the parts (private)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def add_rows(out: np.ndarray, index: npt.ArrayLike, values: npt.ArrayLike) -> None:
    """``out[index[i]] += values[i]`` for every ``i``, repeated indices summed (``np.add.at``).

    One ``np.bincount`` a column: 6x faster than ``np.add.at`` on the 4560 triangles of the
    bird-strike wing (0.23 against 1.43 ms for three corners), summed in another order (the
    result agrees to round-off).

    Args:
        out: (n,) or (n, k) float64 array, added to in place.
        index: (m,) row indices into ``out``.
        values: (m,) or (m, k) values, the shape of ``out``'s rows.
    """
    idx = np.asarray(index, dtype=np.intp).ravel()
    vals = np.asarray(values, dtype=np.float64)
    n = out.shape[0]
    if out.ndim == 1:
        out += np.bincount(idx, weights=vals.reshape(-1), minlength=n)
        return
    vals = vals.reshape(idx.size, out.shape[1])  # (an empty index: no rows, one shape)
    for j in range(out.shape[1]):
        out[:, j] += np.bincount(idx, weights=vals[:, j], minlength=n)
