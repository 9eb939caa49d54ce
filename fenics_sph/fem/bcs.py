"""Boundary conditions and loads of the brick parts.

Nodes are *local* node indices of a part (owned and ghost, in the P1/Q1 DOF order), as returned
by :meth:`fenics_sph.fem.SolidPart.locate_nodes` (a DOLFINx-style geometric locator); facets are
local facet indices, e.g. from ``dolfinx.mesh.locate_entities_boundary`` or ``meshtags.find``.
Every rank lists its ghost copies too, so constraints act identically on owners and ghosts.

Time functions are plain callables ``t -> value`` (LS-DYNA load curves), or constants.

Velocity conditions act in ``constrain`` (after the driver's velocity update), loads in
``compute_forces``:

* :class:`FixedNodes`: ``v_i = 0`` (LS-DYNA *BOUNDARY_SPC),
* :class:`PrescribedVelocity`: ``v_i = g(t)`` (*BOUNDARY_PRESCRIBED_MOTION, VAD = 0),
* :class:`RigidWallPlanar`: nodes behind the wall plane lose their inward normal velocity
  (*RIGIDWALL_PLANAR, frictionless),
* :class:`NodalForce` (*LOAD_NODE), :class:`FacetPressure` (*LOAD_SEGMENT; positive pressure
  pushes against the outward normal), :class:`Gravity` (*LOAD_BODY: ``f = m g``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from fenics_sph._arrays import add_rows

__all__ = [
    "FacetPressure",
    "FixedNodes",
    "Gravity",
    "NodalForce",
    "PrescribedVelocity",
    "RigidWallPlanar",
    "evaluate",
]

TimeFunction = Callable[[float], float] | float


def evaluate(value: Callable[[float], object] | object, t: float) -> np.ndarray:
    """Value of a time function (callable) or constant at ``t`` as a float64 array."""
    return np.asarray(value(t) if callable(value) else value, dtype=np.float64)


def _nodes(nodes: npt.ArrayLike) -> npt.NDArray[np.int32]:
    arr = np.unique(np.asarray(nodes, dtype=np.int32).ravel())
    if arr.size and arr[0] < 0:
        raise ValueError(f"node indices must be >= 0, got {arr[0]}")
    return arr


def _components(components: tuple[int, ...]) -> tuple[int, ...]:
    comps = tuple(int(c) for c in components)
    if not comps or any(c not in (0, 1, 2) for c in comps):
        raise ValueError(f"components must be a non-empty subset of (0, 1, 2), got {components}")
    return comps


@dataclass(frozen=True)
class FixedNodes:
    """Zero velocity in the given components (LS-DYNA *BOUNDARY_SPC).

    Attributes:
        nodes: (k,) int32 local node indices.
        components: velocity components held at zero.
    """

    nodes: npt.NDArray[np.int32]
    components: tuple[int, ...] = (0, 1, 2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", _nodes(self.nodes))
        object.__setattr__(self, "components", _components(self.components))

    def apply(self, t: float, x: np.ndarray, v: np.ndarray) -> None:
        """Zero the constrained components of ``v`` (n, 3) in place."""
        for c in self.components:
            v[self.nodes, c] = 0.0


@dataclass(frozen=True)
class PrescribedVelocity:
    """Prescribed velocity ``v_i = value(t)`` in the given components.

    Attributes:
        nodes: (k,) int32 local node indices.
        value: time function (scalar, or a (len(components),) vector).
        components: velocity components prescribed.
    """

    nodes: npt.NDArray[np.int32]
    value: TimeFunction | Callable[[float], np.ndarray]
    components: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", _nodes(self.nodes))
        object.__setattr__(self, "components", _components(self.components))

    def apply(self, t: float, x: np.ndarray, v: np.ndarray) -> None:
        """Set the prescribed components of ``v`` (n, 3) in place."""
        val = np.broadcast_to(evaluate(self.value, t), (len(self.components),))
        for k, c in enumerate(self.components):
            v[self.nodes, c] = val[k]


@dataclass(frozen=True)
class RigidWallPlanar:
    """Frictionless rigid planar wall (LS-DYNA *RIGIDWALL_PLANAR).

    A node ``a`` with ``(x_a - point) . n <= 0`` (at or behind the wall) and inward velocity
    ``v_a . n < 0`` loses its normal velocity component, ``v_a <- v_a - (v_a . n) n``, as LS-DYNA
    does for nodes that penetrate a rigid wall. The impulse the wall gives the part is
    ``sum m_a (v_a . n)`` over the corrected nodes (see ``SolidPart.wall_impulse``).

    Attributes:
        point: (3,) a point of the plane.
        normal: (3,) the normal pointing to the side where the nodes live (normalised here).
        nodes: (k,) int32 slave nodes (default: all nodes of the part).
    """

    point: npt.NDArray[np.float64]
    normal: npt.NDArray[np.float64]
    nodes: npt.NDArray[np.int32] | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.point, dtype=np.float64).reshape(3)
        n = np.asarray(self.normal, dtype=np.float64).reshape(3)
        norm = float(np.linalg.norm(n))
        if not norm > 0.0:
            raise ValueError(f"RigidWallPlanar: the normal must be non-zero, got {self.normal}")
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "normal", n / norm)
        if self.nodes is not None:
            object.__setattr__(self, "nodes", _nodes(self.nodes))

    def apply(self, t: float, x: np.ndarray, v: np.ndarray, m: np.ndarray, n_owned: int) -> float:
        """Remove the inward normal velocity of penetrating nodes; return the owned impulse."""
        idx = np.arange(x.shape[0]) if self.nodes is None else self.nodes
        # einsum, not @: a BLAS call leaves its threads spinning against the Numba kernels
        gap = np.einsum("ij,j->i", x[idx] - self.point, self.normal)
        vn = np.einsum("ij,j->i", v[idx], self.normal)
        hit = (gap <= 0.0) & (vn < 0.0)
        sel = idx[hit]
        vn_hit = vn[hit]
        v[sel] -= vn_hit[:, None] * self.normal
        owned = sel < n_owned
        return float(-(m[sel[owned]] * vn_hit[owned]).sum())


@dataclass(frozen=True)
class NodalForce:
    """Concentrated force on each listed node (LS-DYNA *LOAD_NODE).

    Attributes:
        nodes: (k,) int32 local node indices (owned and ghost copies: the force is applied to
            the assembled nodal force, the same on every copy).
        force: time function giving the (3,) force on each node.
    """

    nodes: npt.NDArray[np.int32]
    force: Callable[[float], np.ndarray] | npt.ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", _nodes(self.nodes))

    def apply(self, t: float, f: np.ndarray, m: np.ndarray) -> None:
        """Add the force to ``f`` (n, 3)."""
        f[self.nodes] += np.broadcast_to(evaluate(self.force, t), (3,))


@dataclass(frozen=True)
class Gravity:
    """Body force ``f_a = m_a g(t)`` (LS-DYNA *LOAD_BODY).

    Attributes:
        g: time function giving the (3,) acceleration of gravity.
    """

    g: Callable[[float], np.ndarray] | npt.ArrayLike

    def apply(self, t: float, f: np.ndarray, m: np.ndarray) -> None:
        """Add ``m g`` to ``f`` (n, 3)."""
        f += m[:, None] * np.broadcast_to(evaluate(self.g, t), (3,))


@dataclass(frozen=True)
class FacetPressure:
    """Pressure on boundary facets (LS-DYNA *LOAD_SEGMENT), on the current configuration.

    The consistent nodal force of a flat facet is ``f_a = -p A n / k`` on each of its ``k``
    nodes (``A n`` the outward area vector: exact for triangles and parallelograms); warped
    quadrilaterals use the area vector ``(x_2 - x_0) x (x_3 - x_1) / 2`` of their diagonals.
    Only owned facets contribute on a rank; the part reduces ghost node contributions.

    Attributes:
        facets: (k,) int32 local facet indices on the boundary.
        pressure: time function p(t) (positive: compression).
    """

    facets: npt.NDArray[np.int32]
    pressure: TimeFunction

    def __post_init__(self) -> None:
        object.__setattr__(self, "facets", np.asarray(self.facets, dtype=np.int32).ravel())


def pressure_forces(x: np.ndarray, facet_nodes: np.ndarray, p: float, f: np.ndarray) -> None:
    """Add the nodal forces of a pressure ``p`` on facets to ``f``.

    Args:
        x: (n, 3) current positions.
        facet_nodes: (k, 3) triangles or (k, 4) quadrilaterals, nodes in cyclic order with the
            right-hand normal pointing out of the body.
        p: pressure.
        f: (n, 3) forces, added to.
    """
    nv = facet_nodes.shape[1]
    xf = x[facet_nodes]
    if nv == 3:
        area = 0.5 * np.cross(xf[:, 1] - xf[:, 0], xf[:, 2] - xf[:, 0])
    else:
        area = 0.5 * np.cross(xf[:, 2] - xf[:, 0], xf[:, 3] - xf[:, 1])
    fa = (-p / nv) * area
    add_rows(f, facet_nodes.ravel(), np.repeat(fa, nv, axis=0))
