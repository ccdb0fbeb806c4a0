"""A bracketed scalar root by Brent's method (what ``scipy.optimize.brentq`` does).

The chain synchroniser (``plugins/synchronizer.py``) finds a few roots per run; importing
``scipy.optimize`` for them costs 0.2–0.3 s, more than the roots. :func:`brent_root`
is the same algorithm as SciPy's ``brentq`` (Brent 1973, the C routine
``scipy/optimize/Zeros/brentq.c``: inverse quadratic interpolation or secant steps,
safeguarded by bisection, on a bracket that always holds a sign change), with the same
tolerance rule, ``|x − x*| ≤ xtol + rtol·|x|``, and the same defaults. It runs the same
floating operations in the same order, so it usually returns the same double
(``tests/test_roots.py`` compares them).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from polarinterp.errors import NumericalError

__all__ = ["RTOL", "brent_root"]

#: The default relative tolerance, ``4 ε`` (SciPy's ``brentq`` default).
RTOL = 4 * 2.220446049250313e-16


def brent_root(
    f: Callable[[float], float],
    a: float,
    b: float,
    *,
    xtol: float = 2e-12,
    rtol: float = RTOL,
    maxiter: int = 100,
) -> float:
    """A root of ``f`` in ``[a, b]``, where ``f(a)`` and ``f(b)`` differ in sign.

    Parameters
    ----------
    f : callable
        ``float → float``, continuous on the bracket.
    a, b : float
        The bracket.
    xtol, rtol : float
        The root is returned once it is known to within ``xtol + rtol·|x|``
        (``xtol > 0``, ``rtol ≥ 4 ε``).
    maxiter : int
        Iterations before giving up.

    Returns
    -------
    float
        ``x`` with ``f(x) == 0`` or within the tolerance of a sign change of ``f``.

    Raises
    ------
    ValueError
        If ``f(a)`` and ``f(b)`` have the same sign, or a tolerance is out of range.
    NumericalError
        If it does not converge in ``maxiter`` iterations.
    """
    if not xtol > 0.0:
        raise ValueError(f"xtol must be positive, got {xtol!r}")
    if not rtol >= RTOL:
        raise ValueError(f"rtol must be at least {RTOL!r}, got {rtol!r}")
    xpre, xcur = float(a), float(b)
    fpre, fcur = float(f(xpre)), float(f(xcur))
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError(f"f({a!r}) and f({b!r}) have the same sign: no bracket")
    xblk = fblk = spre = scur = 0.0
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):  # keep the best point in xcur
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # secant
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # inverse quadratic interpolation
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry  # a good short step
            else:
                spre = scur = sbis  # bisect
        else:
            spre = scur = sbis  # bisect
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = float(f(xcur))
    raise NumericalError(
        f"Brent's method did not converge in {maxiter} iterations on [{a!r}, {b!r}]"
    )
