"""Classical laminate theory: an orthotropic ply's stiffness, its invariants, quasi-isotropy.

A composite shell runs as the isotropic elastic material of its quasi-isotropic laminate: the
Tsai-Pagano invariants U1, U4 of each ply (:func:`ply_invariants`) averaged with weights area x
ply thickness give ``E = U1 (1 - (U4/U1)^2)`` and ``nu = U4 / U1`` (:func:`quasi_isotropic`).
"""

from __future__ import annotations

__all__ = ["ply_invariants", "ply_stiffness", "quasi_isotropic"]


def ply_stiffness(ea: float, eb: float, prba: float, gab: float) -> tuple[float, ...]:
    """Plane-stress stiffness of an orthotropic ply in its material axes (a, b).

    ``nu_ab = PRBA EA / EB`` (LS-DYNA's PRBA is the minor ratio nu_ba),
    ``Q11 = EA / (1 - nu_ab nu_ba)``, ``Q22 = EB / (1 - nu_ab nu_ba)``,
    ``Q12 = nu_ba EA / (1 - nu_ab nu_ba)``, ``Q66 = GAB`` (Jones, *Mechanics of Composite
    Materials*, 2nd ed., 1999, eq. 2.61).

    Returns:
        (Q11, Q22, Q12, Q66).
    """
    nu_ab = prba * ea / eb
    den = 1.0 - nu_ab * prba
    if not (ea > 0.0 and eb > 0.0 and gab > 0.0 and den > 0.0):
        raise ValueError(f"ply EA {ea:g}, EB {eb:g}, PRBA {prba:g}, GAB {gab:g}: need EA, EB, "
                         "GAB > 0 and nu_ab nu_ba < 1")  # fmt: skip
    return ea / den, eb / den, prba * ea / den, gab


def ply_invariants(ea: float, eb: float, prba: float, gab: float) -> tuple[float, ...]:
    """The Tsai-Pagano invariants U1..U5 of an orthotropic ply (angle independent).

    ``U1 = (3 Q11 + 3 Q22 + 2 Q12 + 4 Q66) / 8``, ``U2 = (Q11 - Q22) / 2``,
    ``U3 = (Q11 + Q22 - 2 Q12 - 4 Q66) / 8``, ``U4 = (Q11 + Q22 + 6 Q12 - 4 Q66) / 8``,
    ``U5 = (Q11 + Q22 - 2 Q12 + 4 Q66) / 8``; the rotated stiffness is
    ``Qbar11 = U1 + U2 cos 2t + U3 cos 4t``, ``Qbar12 = U4 - U3 cos 4t``,
    ``Qbar66 = U5 - U3 cos 4t`` (Tsai and Pagano, *Invariant properties of composite
    materials*, 1968; Jones 1999, eq. 2.93), so the angle averages of Qbar11, Qbar12, Qbar66
    are U1, U4, U5.

    Returns:
        (U1, U2, U3, U4, U5).
    """
    q11, q22, q12, q66 = ply_stiffness(ea, eb, prba, gab)
    return (
        (3.0 * q11 + 3.0 * q22 + 2.0 * q12 + 4.0 * q66) / 8.0,
        (q11 - q22) / 2.0,
        (q11 + q22 - 2.0 * q12 - 4.0 * q66) / 8.0,
        (q11 + q22 + 6.0 * q12 - 4.0 * q66) / 8.0,
        (q11 + q22 - 2.0 * q12 + 4.0 * q66) / 8.0,
    )


def quasi_isotropic(u1: float, u4: float) -> tuple[float, float]:
    """E and nu of the quasi-isotropic laminate of invariants U1, U4.

    ``A11 / h = U1`` and ``A12 / h = U4``, so ``nu = U4 / U1`` and ``E = U1 (1 - nu^2)``
    (Jones 1999, sec. 4.3; exact for quasi-isotropic stacks, e.g. [0/60/-60] or [0/45/-45/90]).
    """
    nu = u4 / u1
    return u1 * (1.0 - nu * nu), nu
