"""The exact geometry of the chamfer crossing: capture, the depth available on the chamfer,
bore entry and the clearance (docs/method.md, "Geometry of the chamfer crossing"; the paper's
eqs 1-4 as corrected there).

Profiles
--------
Both parts are squares whose chamfers are four plane faces, so every horizontal section is a
square and each part is described by a piecewise-linear half-width profile:

- the peg, at height ``u >= 0`` above its tip: ``P(u) = min(p/2, B/2 + u/tan(alpha_peg))``,
  with ``p`` the body width, ``B = p - 2*chamfer_width`` the tip width and
  ``h_peg = chamfer_width*tan(alpha_peg)`` the chamfer height (``P = p/2`` for a sharp peg);
- the hole, at depth ``zeta >= 0`` below its top face:
  ``H(zeta) = max(W/2, b/2 - zeta/tan(alpha_hole))``, with ``W`` the bore width,
  ``b = W + 2*chamfer_width`` the mouth width and ``h_hole = chamfer_width*tan(alpha_hole)``
  (``H = W/2`` for a sharp hole).

With its tip at depth ``z`` the peg is clear of the hole if and only if, at every depth
``zeta`` in ``[0, z]``, ``d_inf + k*P(z - zeta) <= H(zeta)``. The condition only gets harder as
``z`` grows, so the depths the peg can reach form an interval ``[0, z*]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert.geometry.parts import Hole, Misalignment, Peg, check_misalignment, check_parts, factor_and_offset
from peginsert.geometry.scalars import BoolOrArray, FloatOrArray, bool_out, float_out
from peginsert.geometry.yaw import yaw_factor_array

__all__ = [
    "Capture",
    "bore_entry",
    "capture",
    "capture_arrays",
    "chamfer_depth",
    "chamfer_depth_arrays",
    "clearance",
    "crossing_depth",
]


@dataclass(frozen=True)
class Capture:
    """Result of :func:`capture`: does the peg's leading face enter the hole's entry opening?

    Each field is a Python scalar for a scalar misalignment, otherwise an array of the
    misalignment's shape. Notation: ``B_lead`` is the peg's leading-face width (its tip width
    ``B`` if chamfered, else its width ``p``); ``S`` is the hole's entry opening (its mouth
    ``b`` if chamfered, else its width ``W``); ``k`` and ``d_inf`` as in :mod:`peginsert.geometry`.

    Attributes
    ----------
    captured : bool or ndarray of bool
        The exact test ``B_lead*k + 2*d_inf <= S`` (non-strict: a corner exactly on the edge of
        the opening counts as captured, with ``margin == 0`` and ``chamfer_depth == 0``).
    margin : float or ndarray
        Slack of the exact test as a width (m): ``(S - 2*d_inf - k*B_lead)/k``, which is
        ``L_exact - B_lead`` computed so that ``captured == (margin >= 0)`` holds exactly in
        floating point. Require ``margin >= tolerance`` for a robust plan.
    L_exact : float or ndarray
        ``(S - 2*d_inf)/k`` (m): the widest leading face, so yawed and offset, that fits the
        opening.
    L_paper : float or ndarray
        ``S/k - 2*d_inf`` (m): the paper's eq 1 as corrected in docs/method.md (the printed eq 1 is
        wrong even to first order). It agrees with ``L_exact`` to first order and is
        reported for comparison only; it never decides capture.
    """

    captured: BoolOrArray
    margin: FloatOrArray
    L_exact: FloatOrArray
    L_paper: FloatOrArray


def clearance(peg: Peg, hole: Hole) -> float:
    """The radial clearance per side, ``c = (W - p)/2`` (m), > 0.

    Raises
    ------
    ParameterError
        On ``"hole.width"`` when the peg does not fit the bore at all (``p >= W``).
    """
    check_parts(peg, hole)
    return (hole.width - peg.width) / 2


def crossing_depth(peg: Peg, hole: Hole) -> float:
    """Tip depth at which the chamfer crossing ends, ``h_peg + h_hole`` (m).

    At this depth the top of the peg's chamfer (its full-width body, ``h_peg`` above the tip)
    reaches the start of the straight bore (``h_hole`` below the top face): from here on only
    the bore walls can touch the peg. It is the peg's chamfer height for a chamfered peg in a
    sharp hole, the hole's for a sharp peg in a chamfered hole, and 0 with no chamfer. It is the
    value at which :func:`chamfer_depth` saturates.

    Raises
    ------
    ParameterError
        On ``"hole.width"`` when the peg does not fit the bore at all (``p >= W``).
    """
    check_parts(peg, hole)
    return peg.chamfer_height + hole.chamfer_height


def capture(peg: Peg, hole: Hole, mis: Misalignment) -> Capture:
    """Whether the peg's leading face enters the hole's entry opening (docs/method.md, "Geometry
    of the chamfer crossing"; eqs 1-2).

    Parameters
    ----------
    peg, hole : Peg, Hole
        The parts; the peg must fit the bore (``peg.width < hole.width``).
    mis : Misalignment
        Misalignment(s) at first contact, scalar or array-valued.

    Returns
    -------
    Capture
        ``captured`` by the exact test ``B_lead*k + 2*d_inf <= S`` (non-strict), its
        ``margin`` (m), and ``L_exact`` and ``L_paper`` (the corrected eq 1) for comparison.
        Scalars for a scalar ``mis``, arrays of ``mis.shape`` otherwise.

    Raises
    ------
    ParameterError
        For a wrong argument type, or on ``"hole.width"`` when ``peg.width >= hole.width``.

    Notes
    -----
    Capture means the tip can start down the chamfer at all; it is exactly the condition that
    :func:`chamfer_depth` is defined (not NaN). For two sharp parts it is :func:`bore_entry`.
    The paper's eq 2, ``B < L``, uses a strict inequality; the boundary has measure zero, and
    the non-strict form is the closed containment test that :func:`bore_entry` also uses, so
    that ``bore_entry`` implies ``captured`` exactly, in floating point too.
    """
    check_parts(peg, hole)
    check_misalignment("mis", mis)
    lead, entry = _lead_entry(peg, hole)
    k, d = factor_and_offset(mis)
    captured, margin = _capture_test(lead, entry, k, d)
    l_exact = (entry - 2.0 * d) / k
    l_paper = entry / k - 2.0 * d
    return Capture(bool_out(captured), float_out(margin), float_out(l_exact), float_out(l_paper))


def capture_arrays(
    lead_width: ArrayLike, entry_width: ArrayLike, dx: ArrayLike, dy: ArrayLike, dyaw: ArrayLike
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """The exact capture test of :func:`capture`, vectorised over the part dimensions too:
    ``(captured, margin)`` for leading-face widths ``lead_width`` (the peg's tip width, or its
    width if sharp) and entry openings ``entry_width`` (the hole's mouth, or its width if sharp),
    all broadcast together (m, m, m, m, rad). For tolerance studies that sample the parts."""
    k = yaw_factor_array(np.asarray(dyaw, dtype=np.float64))
    d = np.maximum(np.abs(np.asarray(dx, dtype=np.float64)), np.abs(np.asarray(dy, dtype=np.float64)))
    captured, margin = _capture_test(
        np.asarray(lead_width, dtype=np.float64), np.asarray(entry_width, dtype=np.float64), k, d
    )
    return np.asarray(captured, dtype=np.bool_), np.asarray(margin, dtype=np.float64)


def _capture_test(lead: Any, entry: Any, k: Any, d: Any) -> tuple[Any, Any]:
    """``B_lead k + 2 d_inf <= S`` and its margin ``(S - 2 d_inf - k B_lead)/k`` (m)."""
    need = k * lead + 2.0 * d
    return need <= entry, (entry - need) / k


def bore_entry(peg: Peg, hole: Hole, mis: Misalignment) -> BoolOrArray:
    """Whether the peg's full-width body fits the straight bore: ``p*k + 2*d_inf <= W``.

    When it does the peg crosses the chamfer without being held up and drops into the bore.
    Pure translation needs ``d_inf <= c``; pure yaw ``(p/2)(k - 1) <= c``, about
    ``|psi| <= 2c/p`` (``c`` = :func:`clearance`).

    Parameters
    ----------
    peg, hole : Peg, Hole
        The parts; the peg must fit the bore (``peg.width < hole.width``).
    mis : Misalignment
        Misalignment(s), scalar or array-valued.

    Returns
    -------
    bool or ndarray of bool
        A Python bool for a scalar ``mis``, else an array of ``mis.shape``.

    Raises
    ------
    ParameterError
        For a wrong argument type, or on ``"hole.width"`` when ``peg.width >= hole.width``.
    """
    check_parts(peg, hole)
    check_misalignment("mis", mis)
    k, d = factor_and_offset(mis)
    return bool_out(k * peg.width + 2.0 * d <= hole.width)


def chamfer_depth(peg: Peg, hole: Hole, mis: Misalignment) -> FloatOrArray:
    """Depth available on the chamfer, ``z*(dx, dy, psi)`` (m; docs/method.md,
    "Geometry of the chamfer crossing").

    The depth of the peg's tip below the hole's top face when the peg, lowered vertically with
    the misalignment ``mis``, first rests on a chamfer: the largest ``z`` such that
    ``d_inf + k*P(z - zeta) <= H(zeta)`` for every ``zeta`` in ``[0, z]`` (see
    :mod:`peginsert.geometry.chamfer` for the profiles ``P`` and ``H``).

    Parameters
    ----------
    peg, hole : Peg, Hole
        The parts, either, both or neither chamfered; the peg must fit the bore.
    mis : Misalignment
        Misalignment(s), scalar or array-valued.

    Returns
    -------
    float or ndarray
        ``z*`` (m), a Python float for a scalar ``mis``, else an array of ``mis.shape``:

        - ``NaN`` where the peg is not captured (exactly where ``capture(...).captured`` is
          False): its tip lands on the top face outside the opening, and no depth on the
          chamfer is available. ``z*`` is never negative.
        - ``crossing_depth(peg, hole) = h_peg + h_hole`` exactly where :func:`bore_entry` holds:
          nothing holds the peg up and it leaves the chamfer region. ``z*`` is continuous
          there: as the misalignment shrinks to the bore-entry limit the resting depth rises
          to this value.
        - otherwise the resting depth, in ``[0, crossing_depth]`` (below ``crossing_depth``
          except within rounding of the bore-entry limit). For a chamfered peg in a
          sharp hole this is ``((W/2 - d_inf)/k - B/2)*tan(alpha_peg)``; for a sharp peg in
          a chamfered hole ``(b/2 - d_inf - (p/2)*k)*tan(alpha_hole)``.

    Raises
    ------
    ParameterError
        For a wrong argument type, or on ``"hole.width"`` when ``peg.width >= hole.width``.

    Notes
    -----
    With the tip at depth ``z``, ``G(zeta) = H(zeta) - k*P(z - zeta)`` is piecewise linear in
    ``zeta``, with breakpoints only at the hole's bore start ``zeta = h_hole`` and at the
    level ``zeta = z - h_peg`` of the top of the peg's chamfer. Its minimum over ``[0, z]`` is
    therefore at ``zeta = 0`` (the mouth edge against the peg's flank), ``zeta = z`` (the tip
    against the hole's flank), ``zeta = h_hole`` (the bore-start edge against the peg's
    flank, once ``z >= h_hole``) or ``zeta = z - h_peg`` (the peg's chamfer-body edge against
    the hole's flank, once ``z >= h_peg``). Each of these four constraints is non-increasing
    and piecewise linear in ``z`` with one kink, so each bounds ``z`` by an exact closed form;
    ``z*`` is the least of the four bounds and ``crossing_depth``. No iteration is involved.
    """
    check_parts(peg, hole)
    check_misalignment("mis", mis)
    k, d = factor_and_offset(mis)
    z = _chamfer_depth(
        peg.width / 2,
        peg.tip_width / 2,
        hole.width / 2,
        hole.mouth_width / 2,
        peg.chamfer_height,
        hole.chamfer_height,
        math.tan(peg.chamfer_angle),
        math.tan(hole.chamfer_angle),
        k,
        d,
    )
    return float_out(z)


def chamfer_depth_arrays(
    peg_width: ArrayLike,
    peg_chamfer_width: ArrayLike,
    peg_chamfer_angle: ArrayLike,
    hole_width: ArrayLike,
    hole_chamfer_width: ArrayLike,
    hole_chamfer_angle: ArrayLike,
    dx: ArrayLike,
    dy: ArrayLike,
    dyaw: ArrayLike,
) -> NDArray[np.float64]:
    """:func:`chamfer_depth` vectorised over the part dimensions too (all broadcast together;
    m and rad, as the study's quantities), for tolerance studies that sample the parts: the
    depth below the real top face at which each peg first rests on a chamfer (NaN where it is
    not captured)."""
    f = [
        np.asarray(a, dtype=np.float64)
        for a in (peg_width, peg_chamfer_width, peg_chamfer_angle, hole_width, hole_chamfer_width, hole_chamfer_angle)
    ]
    pw, pcw, pca, hw, hcw, hca = f
    tan_peg, tan_hole = np.tan(pca), np.tan(hca)
    k = yaw_factor_array(np.asarray(dyaw, dtype=np.float64))
    d = np.maximum(np.abs(np.asarray(dx, dtype=np.float64)), np.abs(np.asarray(dy, dtype=np.float64)))
    z = _chamfer_depth(
        pw / 2, pw / 2 - pcw, hw / 2, hw / 2 + hcw, pcw * tan_peg, hcw * tan_hole, tan_peg, tan_hole, k, d
    )
    return np.asarray(z, dtype=np.float64)


def _chamfer_depth(
    half_p: Any,
    half_tip: Any,
    half_w: Any,
    half_mouth: Any,
    h_peg: Any,
    h_hole: Any,
    tan_peg: Any,
    tan_hole: Any,
    k: Any,
    d: Any,
) -> Any:
    """The four bounds of :func:`chamfer_depth`'s notes, broadcast over every argument."""
    captured = k * (2 * half_tip) + 2.0 * d <= 2 * half_mouth
    enters = k * (2 * half_p) + 2.0 * d <= 2 * half_w
    z_end = h_peg + h_hole
    inf = np.inf
    # zeta = 0: the mouth edge (half-width b/2) against the peg's flank P(z).
    r0 = (half_mouth - d) / k
    z0 = np.where(r0 >= half_p, inf, (r0 - half_tip) * tan_peg)
    # zeta = z: the peg's tip (B/2) against the hole's flank H(z).
    q_tip = k * half_tip + d
    z_tip = np.where(q_tip <= half_w, inf, (half_mouth - q_tip) * tan_hole)
    # zeta = h_hole: the bore-start edge (W/2) against the peg's flank P(z - h_hole).
    r3 = (half_w - d) / k
    z3 = np.where(r3 >= half_p, inf, np.maximum(h_hole, h_hole + (r3 - half_tip) * tan_peg))
    # zeta = z - h_peg: the peg's body edge (p/2) against the hole's flank H(z - h_peg).
    q_body = k * half_p + d
    z4 = np.where(q_body <= half_w, inf, np.maximum(h_peg, h_peg + (half_mouth - q_body) * tan_hole))
    z = np.minimum(np.minimum(z0, z_tip), np.minimum(z3, z4))
    z = np.clip(z, 0.0, z_end)
    z = np.where(enters, z_end, z)
    return np.where(captured, z, np.nan)


def _lead_entry(peg: Peg, hole: Hole) -> tuple[float, float]:
    """The peg's leading-face width and the hole's entry opening (m)."""
    return peg.tip_width, hole.mouth_width
