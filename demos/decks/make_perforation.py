"""Write a perforation deck: a blunt steel projectile against a 12 mm Weldox 460 E plate.

The test of Borvik, Langseth, Hopperstad and Malo (*Int. J. Impact Eng.* 27 (2002) 19-35):
a flat-nosed hardened steel projectile of 20 mm diameter and 197 g against a 12 mm plate of
Weldox 460 E, which fails by shear plugging. As a quarter model (the planes x = 0 and y = 0
are planes of symmetry), in the units mm, ms, g (so N, MPa, mm/ms = m/s, g/mm^3, mJ):

* part 1, the projectile: SPH particles in rings of spacing ``dx_sph`` (by default
  ``DX_PER_H`` = 1.25 times the plate's ``h``, see below; ``lattice="polar"``, the
  default: the outermost ring at R - dx/2, so that with the contact thickness dx/2 the nose's
  edge is the circle R; ``"cubic"`` a simple cubic lattice cut at R, whose corner particles
  stick out to 9.88 mm at dx 1.25) filling a quarter cylinder of radius 10 mm, whose length
  (about 80 mm) is chosen so that the quarter carries 197 / 4 g, ``*MAT_PLASTIC_KINEMATIC``
  (hardened Arne tool steel, HRC 53: E 204 GPa, nu 0.33, yield 1900 MPa, tangent modulus
  15 GPa), moving at -V along z. SPH because the
  code's contact takes particles as slave nodes against brick faces (no brick-to-brick contact),
  ``*BOUNDARY_SPH_SYMMETRY_PLANE`` at x = 0 and y = 0;
* part 2, the plate: one-point hexahedra (ELFORM 1, stiffness hourglass control QM 0.1), cells
  of ``h`` mm (12 / h through the thickness) out to ``r_fine`` in x and y (the plug zone),
  growing geometrically by ``growth`` to the clamped edge at ``r_out``. ``*MAT_JOHNSON_COOK``
  with the Weldox 460 E constants of Borvik, Hopperstad, Berstad and Langseth (*Eur. J. Mech.
  A/Solids* 20 (2001) 685-712) and a linear EOS; a point whose Johnson-Cook damage reaches 1
  erodes its hexahedron (EROD 0). ``*BOUNDARY_SPC_SET``: x fixed on x = 0, y on y = 0, all
  three on the outer edges;
* ``*CONTACT_AUTOMATIC_NODES_TO_SURFACE``: the particles against the plate's faces (which
  follow the erosion), SOFT 1;
* optionally ``*DEFINE_ADAPTIVE_SOLID_TO_SPH`` (ICPL 0): a failed hexahedron becomes NQ^3
  particles of part 3 instead of vanishing.

The particles are the contact's slave nodes: a nodes-to-surface contact holds the plate's
surface at the particles only, and between them the surface is free. With particles much
coarser than the plate's cells (1.25 mm on 0.5 mm cells, 2.5 h) the surface nodes between the
particles are squeezed up past the particles' centres at the first impact (+-500 m/s, twice
the impact speed; cells then erode at the surface and the contact check stops the run); with
2 h it happens too, with 1.25 h (0.625 mm) it does not, see
``tests/test_perforation_deck.py::test_coarse_particles_let_the_plate_surface_extrude``.
So the spacing follows the plate (the slave no coarser than about a master cell, the usual
rule of a one-way nodes-to-surface contact).

``python make_perforation.py --velocity 200 --out perforation.k`` writes one deck; the demo
``demos/demo_perforation.py`` writes and runs one per impact speed.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fenics_sph.fem.meshes import tensor_hexahedra

# Projectile (Borvik et al. 2002): 20 mm diameter, 197 g, hardened tool steel
PROJ_RADIUS = 10.0  # mm
PROJ_MASS = 197.0  # g
PROJ_RHO = 7.85e-3  # g/mm^3
PROJ_E, PROJ_NU, PROJ_SIGY, PROJ_ETAN = 204.0e3, 0.33, 1900.0, 15.0e3  # MPa
# Weldox 460 E (Borvik et al. 2001): elastic constants, JC strength and damage
PLATE_THICK = 12.0  # mm
RHO, E, NU = 7.85e-3, 200.0e3, 0.33  # g/mm^3, MPa
JC_A, JC_B, JC_N, JC_C, JC_M = 490.0, 807.0, 0.73, 0.0114, 0.94  # MPa, MPa, -, -, -
TM, TR, CP = 1800.0, 293.0, 452.0  # K, K, mJ/(g K) = J/(kg K)
EPSO = 5.0e-4 * 1.0e-3  # 5e-4 /s in 1/ms
D1, D2, D3, D4, D5 = 0.0705, 1.732, -0.54, -0.015, 0.0
DC, PD = 0.3, 0.0  # critical damage and damage threshold (Borvik et al. 2001, MAT 107)
#: the projectile's particle spacing over the plate's cell size h when ``dx_sph`` is not given
DX_PER_H = 1.25


@dataclass(frozen=True)
class PerforationSetup:
    """The deck's parameters (lengths in mm, speed in m/s, times in ms).

    Attributes:
        velocity: impact speed.
        h: plate cell size in the plug zone (and through the thickness).
        dx_sph: projectile particle spacing (0: ``DX_PER_H`` h, 1.25 mm at h = 1 mm).
        r_fine: half-width of the fine (plug) zone.
        r_out: half-width of the quarter plate (clamped there).
        growth: ratio of successive cell widths outside the fine zone.
        gap: initial gap between the projectile's lowest particles' contact thickness and
            the plate.
        end_time: ENDTIM.
        adaptive: failed hexahedra become SPH particles (ICPL 0) instead of vanishing.
        nq: particles per cell edge of a converted hexahedron.
        length: projectile length override (None: from the mass).
        qm: plate hourglass coefficient (stiffness form).
        clamped: clamp the plate's outer edges (False: free, so that no support takes
            momentum: the tests' conservation check).
        max_steps: ENDCYC (0: none).
        damage: Johnson-Cook D1-D5 of the plate.
        elform: the plate's *SECTION_SOLID ELFORM (1 one-point with hourglass control, 2
            selective-reduced 2 x 2 x 2).
        material: the plate's model: 107 ``*MAT_MODIFIED_JOHNSON_COOK`` (Borvik's coupled
            damage: the deviator softens as (1 - beta D), erosion at D = DC = 0.3) or 15
            ``*MAT_JOHNSON_COOK`` with a linear EOS (no softening, erosion at D = 1).
        beta: MAT 107 BETA, the damage coupling (0: none).
        mesh: "ogrid" (a quarter disk: square core, rings of spacing h across ``band``, graded
            outwards) or "box" (the square of ``graded`` lines: h out to r_fine).
        band: inner and outer radius of the O-grid's fine annulus (the nose's rim at 10 mm).
        core: half-width of the O-grid's square core over band[0] (< 0.707).
        n_core: cells along the core's edge (0: from ``aspect``).
        aspect: largest sector width over h at the band's middle radius (when n_core is 0).
        lattice: the projectile's particles: "cubic" (a simple cubic lattice of ``dx_sph``
            cut at the radius: the nose's edge is jagged, its outermost particles between
            R - 0.8 dx and R - 0.1 dx) or "polar" (rings of spacing ``dx_sph`` whose outermost
            lies at R - dx / 2 all round, so that with the contact thickness dx / 2 the nose's
            edge is the circle R, as a flat punch's).
    """

    velocity: float = 200.0
    h: float = 1.0
    dx_sph: float = 0.0
    r_fine: float = 14.0
    r_out: float = 50.0
    growth: float = 1.25
    gap: float = 0.05
    end_time: float = 0.3
    adaptive: bool = False
    nq: int = 2
    length: float | None = None
    qm: float = 0.1
    clamped: bool = True
    max_steps: int = 0
    damage: tuple[float, float, float, float, float] = (D1, D2, D3, D4, D5)
    elform: int = 1
    mesh: str = "ogrid"
    material: int = 107
    beta: float = 1.0
    band: tuple[float, float] = (7.0, 13.0)
    core: float = 0.5
    n_core: int = 0
    aspect: float = 3.0
    lattice: str = "polar"

    def __post_init__(self) -> None:
        if self.dx_sph == 0.0:  # the spacing follows the plate's cells
            object.__setattr__(self, "dx_sph", DX_PER_H * self.h)
        if not self.dx_sph > 0.0:
            raise ValueError(f"PerforationSetup: dx_sph must be > 0 (or 0), got {self.dx_sph}")


def graded(h: float, r_fine: float, r_out: float, growth: float) -> np.ndarray:
    """Node coordinates 0 .. r_out: spacing h up to r_fine, then growing by ``growth``."""
    n_fine = max(1, round(r_fine / h))
    xs = list(np.arange(n_fine + 1) * h)
    w = h
    while xs[-1] < r_out - 1e-9:
        w *= growth
        xs.append(min(xs[-1] + w, r_out))
    if len(xs) > n_fine + 2 and xs[-1] - xs[-2] < 0.5 * (xs[-2] - xs[-3]):
        xs.pop(-2)  # no sliver at the edge
    return np.asarray(xs)


def polar_radii(
    h: float, band: tuple[float, float], r_out: float, growth: float, dtheta: float
) -> np.ndarray:
    """Ring radii band[0] .. r_out: spacing about h across the band, then growing by ``growth``
    but never wider than the sector (r dtheta), so that cells stay square in plan."""
    n_band = max(1, round((band[1] - band[0]) / h))
    rs = list(band[0] + (band[1] - band[0]) * np.arange(n_band + 1) / n_band)
    w = (band[1] - band[0]) / n_band
    while rs[-1] < r_out - 1e-9:
        w = max(min(w * growth, rs[-1] * dtheta), w)
        rs.append(min(rs[-1] + w, r_out))
    if len(rs) > n_band + 2 and rs[-1] - rs[-2] < 0.5 * (rs[-2] - rs[-3]):
        rs.pop(-2)  # no sliver at the edge
    return np.asarray(rs)


def n_core(s: PerforationSetup) -> int:
    """Cells along an edge of the O-grid's square core (the quarter has 2 n_core sectors).

    ``s.n_core`` when given, else the smallest n whose sectors are at most ``s.aspect`` h wide
    at the middle of the band.
    """
    if s.n_core > 0:
        return s.n_core
    arc = 0.5 * math.pi * 0.5 * (s.band[0] + s.band[1])
    return max(1, math.ceil(arc / (2.0 * s.aspect * s.h) - 1e-9))


def ogrid_quads(s: PerforationSetup) -> tuple[np.ndarray, np.ndarray]:
    """The quarter disk's O-grid: nodes (m, 2) and quadrilaterals (k, 4, counter-clockwise).

    A square core [0, a]^2 (a = core * band[0]) of n x n cells under the nose; rings blended
    from the square's outer edges to the circle r = band[0], their radial spacing going from
    a / n to h on the diagonal (wider towards the axes); circular rings of spacing about h
    across the band; rings growing by ``growth`` to r_out. Every ring has the 2 n sectors of
    the core's outer edges, equal in angle on the circles.
    """
    n = n_core(s)
    a = s.core * s.band[0]
    if not a * math.sqrt(2.0) < s.band[0] - 1e-9:
        raise ValueError(
            f"PerforationSetup: the core's corner a sqrt(2) = {a * math.sqrt(2.0):g} mm must "
            f"lie inside band[0] = {s.band[0]:g} mm (core < 0.707)"
        )
    g = np.linspace(0.0, a, n + 1)
    cx, cy = np.meshgrid(g, g, indexing="ij")
    nodes = [np.column_stack([cx.ravel(), cy.ravel()])]
    cid = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = [np.column_stack([cid[:-1, :-1].ravel(), cid[1:, :-1].ravel(),
                              cid[1:, 1:].ravel(), cid[:-1, 1:].ravel()])]  # fmt: skip
    # the core's outer boundary by angle: x = a (j = 0..n), then y = a (i = n-1..0)
    ring = np.concatenate([cid[n, :], cid[n - 1 :: -1, n]])
    sq = nodes[0][ring]
    theta = 0.5 * math.pi * np.arange(2 * n + 1) / (2 * n)
    circ = np.column_stack([np.cos(theta), np.sin(theta)])
    circ[-1, 0] = 0.0  # exactly on the symmetry plane x = 0
    # transition rings: spacing from a / n at the square to h at the circle, counted on the
    # diagonal (the shortest ray, band[0] - a sqrt 2), so that no ring is thinner than that
    gap = s.band[0] - a * math.sqrt(2.0)
    s0, s1 = a / n, s.h
    m = max(1, round(gap / (0.5 * (s0 + s1))))
    w = np.linspace(s0, s1, m)
    ts = np.cumsum(w) / w.sum()
    rings = [(1.0 - t) * sq + t * s.band[0] * circ for t in ts[:-1]]
    radii = polar_radii(s.h, s.band, s.r_out, s.growth, 0.25 * math.pi / n)
    rings += [r * circ for r in radii]
    count = nodes[0].shape[0]
    prev = ring
    nb = 2 * n + 1
    for pts in rings:
        ids = count + np.arange(nb)
        nodes.append(pts)
        count += nb
        quads.append(np.column_stack([prev[:-1], ids[:-1], ids[1:], prev[1:]]))
        prev = ids
    return np.concatenate(nodes), np.concatenate(quads)


def plate_mesh(s: PerforationSetup) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (m, 3) and hexahedra (k, 8, LS-DYNA order, 0-based) of the quarter plate.

    The plate spans the quarter disk of radius r_out (O-grid, ``mesh="ogrid"``) or the square
    0 <= x, y <= r_out (``mesh="box"``), and -12 <= z <= 0 (impact face at z = 0), with
    round(12 / h) layers through the thickness.
    """
    nz = max(1, round(PLATE_THICK / s.h))
    zs = np.linspace(-PLATE_THICK, 0.0, nz + 1)
    if s.mesh == "box":
        xs = graded(s.h, s.r_fine, s.r_out, s.growth)
        return tensor_hexahedra(xs, xs, zs)
    if s.mesh != "ogrid":
        raise ValueError(f"PerforationSetup: mesh must be 'ogrid' or 'box', got {s.mesh!r}")
    xy, quads = ogrid_quads(s)
    nn = xy.shape[0]
    nodes = np.column_stack([np.tile(xy, (nz + 1, 1)), np.repeat(zs, nn)])
    k = np.arange(nz)[:, None, None] * nn
    bottom = quads[None, :, :] + k
    hexes = np.concatenate([bottom, bottom + nn], axis=2).reshape(-1, 8)
    return nodes, hexes


def hex_quality(nodes: np.ndarray, hexes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scaled corner Jacobians and edge aspect ratios of hexahedra (LS-DYNA node order).

    Args:
        nodes: (m, 3) coordinates.
        hexes: (k, 8) 0-based node indices.

    Returns:
        (k,) the smallest of the 8 corner Jacobians det[e1, e2, e3] / (|e1| |e2| |e3|) (1 for a
        cuboid, <= 0 for an inverted or degenerate corner) and (k,) the longest over the
        shortest of the 12 edges.
    """
    x = nodes[hexes]  # (k, 8, 3)
    # each corner's three edges, ordered so that the triple is right-handed for a good hex
    nbr = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7],
                    [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]])  # fmt: skip
    e = x[:, nbr, :] - x[:, :, None, :]  # (k, 8, 3, 3)
    det = np.linalg.det(e)
    scale = np.prod(np.linalg.norm(e, axis=3), axis=2)
    jac = (det / scale).min(axis=1)
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                      [0, 4], [1, 5], [2, 6], [3, 7]])  # fmt: skip
    lens = np.linalg.norm(x[:, edges[:, 1]] - x[:, edges[:, 0]], axis=2)
    return jac, lens.max(axis=1) / lens.min(axis=1)


def projectile_lattice(s: PerforationSetup) -> tuple[np.ndarray, np.ndarray]:
    """Particle positions (n, 3) of the quarter projectile and their masses (n,).

    ``s.lattice`` "cubic": lattice points ((i + 1/2) dx, (j + 1/2) dx) inside the radius, each
    of mass RO dx^3. "polar": rings at r_k = (k + 1/2) dr, k = 0 .. round(R / dx) - 1, each
    with round(pi r_k / (2 dx)) (at least 1) particles at the angles (j + 1/2) dtheta of the
    quarter, each the mass RO dx (pi / 2) r_k dr / n_k of its share of the quarter annulus
    [k dr, (k + 1) dr] (dr = R / round(R / dx): the disk's mass is RO dx pi R^2 / 4 and the
    outermost ring lies at R - dr / 2). Layers of dx from
    just above the plate; their number makes the quarter's mass 197 / 4 g (or ``length`` / dx
    layers when given).
    """
    dx = s.dx_sph
    if s.lattice == "cubic":
        k = math.ceil(PROJ_RADIUS / dx)
        c = (np.arange(k) + 0.5) * dx
        gx, gy = np.meshgrid(c, c, indexing="ij")
        inside = gx**2 + gy**2 <= PROJ_RADIUS**2
        disk = np.stack([gx[inside], gy[inside]], axis=1)
        dm = np.full(disk.shape[0], PROJ_RHO * dx**3)
    elif s.lattice == "polar":
        rings, masses = [], []
        nr = max(1, round(PROJ_RADIUS / dx))
        dr = PROJ_RADIUS / nr
        for k in range(nr):
            r = (k + 0.5) * dr
            n = max(1, round(0.5 * math.pi * r / dx))
            th = (np.arange(n) + 0.5) * (0.5 * math.pi / n)
            rings.append(np.column_stack([r * np.cos(th), r * np.sin(th)]))
            masses.append(np.full(n, PROJ_RHO * dx * (0.5 * math.pi * r * dr) / n))
        disk, dm = np.concatenate(rings), np.concatenate(masses)
    else:
        raise ValueError(f"PerforationSetup: lattice must be 'cubic' or 'polar', got {s.lattice!r}")
    if s.length is None:
        layers = max(1, round(PROJ_MASS / 4.0 / dm.sum()))
    else:
        layers = max(1, round(s.length / dx))
    z0 = 0.5 * dx + s.gap  # the lowest particles' contact thickness is dx / 2
    zl = z0 + np.arange(layers) * dx
    pts = np.concatenate([np.column_stack([disk, np.full(disk.shape[0], z)]) for z in zl])
    return pts, np.tile(dm, layers)


def _card(*vals: float | int | str) -> str:
    """One fixed-format card of 10-character fields."""
    out = []
    for v in vals:
        if isinstance(v, str):
            out.append(f"{v:>10s}")
        elif isinstance(v, int):
            out.append(f"{v:10d}")
        else:
            out.append(f"{v:10.4g}")
    return "".join(out)


def _node_set(sid: int, ids: np.ndarray) -> list[str]:
    lines = ["*SET_NODE_LIST", _card(sid, 0.0, 0.0, 0.0, 0.0)]
    for k in range(0, ids.size, 8):
        lines.append("".join(f"{int(i):10d}" for i in ids[k : k + 8]))
    return lines


def _plate_material(s: PerforationSetup) -> list[str]:
    """The plate's *MAT cards (MID 2) and, for MAT 15, its *EOS_LINEAR_POLYNOMIAL (EOSID 2)."""
    if s.material == 107:
        return [
            "*MAT_MODIFIED_JOHNSON_COOK",
            "$      mid        ro         e        pr      beta       xsi        cp     alpha",
            _card(2, RHO, E, NU, s.beta, 0.9, CP, 0.0),
            "$    e0dot        tr        tm        t0     flag1     flag2",
            _card(EPSO, TR, TM, TR, 0, 0),
            "$        a         b         n         c         m",
            _card(JC_A, JC_B, JC_N, JC_C, JC_M),
            "$       q1        c1        q2        c2",
            _card(0.0, 0.0, 0.0, 0.0),
            "$       dc        pd        d1        d2        d3        d4        d5",
            _card(DC, PD, *s.damage),
            "$       tc      tauc",
            _card(0.0, 0.0),
        ]
    if s.material != 15:
        raise ValueError(f"PerforationSetup: material must be 107 or 15, got {s.material}")
    g = E / (2.0 * (1.0 + NU))
    k_bulk = E / (3.0 * (1.0 - 2.0 * NU))
    return [
        "*MAT_JOHNSON_COOK",
        "$      mid        ro         g         e        pr       dtf        vp    rateop",
        _card(2, RHO, g, E, NU, 0.0, 0.0, 0.0),
        "$        a         b         n         c         m        tm        tr      epso",
        _card(JC_A, JC_B, JC_N, JC_C, JC_M, TM, TR, EPSO),
        "$       cp        pc     spall        it        d1        d2        d3        d4",
        _card(CP, 0.0, 0.0, 0.0, *s.damage[:4]),
        "$       d5      c2/p      erod     efmin    numint",
        _card(s.damage[4], 0.0, 0.0, 0.0, 0.0),
        "*EOS_LINEAR_POLYNOMIAL",
        "$    eosid        c0        c1",
        _card(2, 0.0, k_bulk),
    ]


def deck_text(s: PerforationSetup) -> str:
    """The keyword deck as text."""
    plate, hexes = plate_mesh(s)
    proj, mass = projectile_lattice(s)
    nid0 = 10 ** (len(str(plate.shape[0])) + 1) + 1  # particles after the plate nodes
    pmass = float(mass.sum()) * 4.0
    lines = [
        "*KEYWORD",
        "*TITLE",
        "blunt projectile against a 12 mm Weldox 460 E plate (quarter model)",
        "$ Units: mm, ms, g -> N, MPa, mm/ms = m/s, g/mm^3, mJ. Written by make_perforation.py",
        f"$ projectile: {proj.shape[0]} SPH particles (dx {s.dx_sph:g} mm) = {pmass:.2f} g in the"
        f" full model, {s.velocity:g} m/s, {s.lattice} lattice",
        f"$ plate: {hexes.shape[0]} hexahedra ({s.mesh}), {s.h:g} mm in the plug zone, clamped"
        f" at {s.r_out:g} mm",
        "*CONTROL_TERMINATION",
        _card(s.end_time, s.max_steps, 0.0, 0.0, 0.0),
        "*CONTROL_TIMESTEP",
        _card(0.0, 0.9, 0, 0.0, 0.0, 0, 0, 0),
        "*CONTROL_SPH",
        "$     ncbs     boxid        dt      idim   nmneigh      form     start      maxv",
        _card(1, 0, 1.0e20, 3, 150, 0, 0.0, 1.0e15),
        "*CONTROL_BULK_VISCOSITY",
        _card(1.5, 0.06, 1),
        "*DATABASE_BINARY_D3PLOT",
        _card(s.end_time / 10, 0, 0, 0, 0),
        "*DATABASE_GLSTAT",
        _card(s.end_time / 150, 0, 0, 1),
        "*DATABASE_MATSUM",
        _card(s.end_time / 150, 0, 0, 1),
        "*PART",
        "projectile (SPH, hardened tool steel)",
        _card(1, 1, 1, 0, 0, 0, 0, 0),
        "*SECTION_SPH",
        _card(1, 1.2, 0.2, 2.0, 0.0, 1.0e20, 0.0, 0),
        "*MAT_PLASTIC_KINEMATIC",
        "$      mid        ro         e        pr      sigy      etan      beta",
        _card(1, PROJ_RHO, PROJ_E, PROJ_NU, PROJ_SIGY, PROJ_ETAN, 1.0),
        _card(0.0, 0.0, 0.0, 0.0),
        "*PART",
        "plate (one-point hexahedra, Weldox 460 E)",
        _card(2, 2, 2, 2 if s.material == 15 else 0, 1, 0, 0, 0),
        "*SECTION_SOLID",
        _card(2, s.elform, 0),
        "*HOURGLASS",
        "$     hgid       ihq        qm       ibq        q1        q2    qb/vdc        qw",
        _card(1, 5, s.qm, 0, 1.5, 0.06, 0.1, 0.1),
        "$ Weldox 460 E: Borvik, Hopperstad, Berstad, Langseth, Eur. J. Mech. A/Solids 20 (2001)",
        *_plate_material(s),
        "*INITIAL_VELOCITY_GENERATION",
        _card(1, 2, 0.0, 0.0, 0.0, -s.velocity, 0, 0),
        _card(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0),
        "*BOUNDARY_SPH_SYMMETRY_PLANE",
        _card(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        "*BOUNDARY_SPH_SYMMETRY_PLANE",
        _card(0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
    ]
    tol = 1e-9
    on_x0 = np.flatnonzero(np.abs(plate[:, 0]) < tol) + 1
    on_y0 = np.flatnonzero(np.abs(plate[:, 1]) < tol) + 1
    if s.mesh == "box":
        outer = np.maximum(plate[:, 0], plate[:, 1])
    else:
        outer = np.hypot(plate[:, 0], plate[:, 1])
    edge = np.flatnonzero(outer > s.r_out - 1e-6) + 1
    lines += [*_node_set(1, on_x0), "*BOUNDARY_SPC_SET", _card(1, 0, 1, 0, 0, 0, 0, 0)]
    lines += [*_node_set(2, on_y0), "*BOUNDARY_SPC_SET", _card(2, 0, 0, 1, 0, 0, 0, 0)]
    if s.clamped:
        lines += [*_node_set(3, edge), "*BOUNDARY_SPC_SET", _card(3, 0, 1, 1, 1, 0, 0, 0)]
    lines += [
        "*CONTACT_AUTOMATIC_NODES_TO_SURFACE_ID",
        _card(1) + "projectile to plate",
        _card(1, 2, 3, 3, 0, 0, 0, 0),
        _card(0.0, 0.0, 0.0, 0.0, 10.0, 0, 0.0, 1.0e20),
        _card(1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0),
        _card(1, 0.3, 0, 1.025, 2.0, 2, 0, 1),
    ]
    if s.adaptive:
        lines += [
            "*DEFINE_ADAPTIVE_SOLID_TO_SPH",
            "$     ipid     itype        nq     ipsph     issph      icpl",
            _card(2, 1, s.nq, 3, 3, 0),
            "*SECTION_SPH",
            _card(3, 1.2, 0.2, 2.0, 0.0, 1.0e20, 0.0, 0),
        ]
    lines += ["*NODE"]
    lines += [f"{k + 1:8d}{p[0]:16.8g}{p[1]:16.8g}{p[2]:16.8g}{0:8d}{0:8d}"
              for k, p in enumerate(plate)]  # fmt: skip
    lines += [f"{nid0 + k:8d}{p[0]:16.8g}{p[1]:16.8g}{p[2]:16.8g}{0:8d}{0:8d}"
              for k, p in enumerate(proj)]  # fmt: skip
    lines += ["*ELEMENT_SOLID"]
    lines += [f"{k + 1:8d}{2:8d}" + "".join(f"{q + 1:8d}" for q in h) for k, h in enumerate(hexes)]
    lines += ["*ELEMENT_SPH"]
    lines += [f"{nid0 + k:8d}{1:8d}{mk:16.8e}{0:8d}" for k, mk in enumerate(mass.tolist())]
    lines.append("*END")
    return "\n".join(lines) + "\n"


def main() -> None:
    """Parse the options and write the deck."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    d = PerforationSetup()
    parser.add_argument("--velocity", type=float, default=d.velocity, help="impact speed (m/s)")
    parser.add_argument("--h", type=float, default=d.h, help="plate cell size (mm)")
    parser.add_argument("--dx-sph", type=float, default=0.0,
                        help=f"particle spacing (mm; 0: {DX_PER_H:g} h)")  # fmt: skip
    parser.add_argument("--r-fine", type=float, default=d.r_fine, help="fine zone (mm)")
    parser.add_argument("--r-out", type=float, default=d.r_out, help="clamped edge (mm)")
    parser.add_argument("--end-time", type=float, default=d.end_time, help="ENDTIM (ms)")
    parser.add_argument("--adaptive", action="store_true", help="failed cells become SPH")
    parser.add_argument("--elform", type=int, default=d.elform, help="plate ELFORM (1 or 2)")
    parser.add_argument("--mesh", default=d.mesh, help="plate mesh: ogrid or box")
    parser.add_argument("--material", type=int, default=d.material, help="plate MAT: 107 or 15")
    parser.add_argument("--lattice", default=d.lattice, help="projectile: cubic or polar")
    parser.add_argument("--out", default="perforation.k", help="deck file")
    a = parser.parse_args()
    s = PerforationSetup(velocity=a.velocity, h=a.h, dx_sph=a.dx_sph, r_fine=a.r_fine,
                         r_out=a.r_out, end_time=a.end_time, adaptive=a.adaptive,
                         elform=a.elform, mesh=a.mesh, material=a.material,
                         lattice=a.lattice)  # fmt: skip
    Path(a.out).write_text(deck_text(s))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
