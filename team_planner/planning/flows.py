"""Elementary potential flows: sources and sinks about a circle, and the Joukowsky map.

Complex convention (used throughout the package): a point is ``z = x + 1j*y`` in metres and a
velocity is ``u + 1j*v`` in metres per second. The complex potential ``w = phi + 1j*psi`` has the
derivative ``dw/dz = u - 1j*v`` (paper eq. 2), so a velocity is ``conj(dw/dz)``.

Two planes appear (paper sect. 2.2): the *circle plane* C, where the obstacle is a circle of
radius ``r`` centred at the origin, and the *ellipse plane* E, where it is an ellipse centred at
the origin with its major axis on the real axis. The Joukowsky map ``J(z_c) = z_c + lam**2/z_c``
takes C to E. Every function broadcasts over numpy arrays of any shape and, like numpy itself,
returns inf or nan (with a RuntimeWarning) at a singular point: on a source, or where J' = 0.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def point_potential(z, at, strength, center=0j, radius=0.0):
    """Complex potential of a source (strength > 0) or sink (< 0) next to a circle.

    Milne-Thomson's circle theorem with the conjugates the extracted paper lost (ERRATA 1)::

        w(z) = Q/2pi * [log(z - c) + log(r**2/(z - b) + conj(b) - conj(c))]

    so that ``Im(w)`` is constant (modulo ``Q``, the branch of the logarithm) on ``|z - b| = r``.
    ``radius = 0`` is free space. Units: ``z, at, center`` m; ``strength`` m^2/s; ``w`` m^2/s.
    """
    image = radius**2 / (z - center) + np.conj(center - at)
    return strength / TWO_PI * (np.log(z - at) + np.log(image))


def point_dwdz(z, at, strength, radius=0.0):
    """``dw/dz`` of :func:`point_potential` for a circle centred at the origin.

    ``dw/dz = Q/2pi * [1/(z - c) - r**2 / (z * (r**2 - conj(c) * z))]``: the source itself, its
    image of equal strength at ``r**2/conj(c)`` and one of opposite strength at the centre.
    """
    image = radius**2 / (z * (radius**2 - np.conj(at) * z))
    return strength / TWO_PI * (1.0 / (z - at) - image)


def joukowsky(z_c, lam):
    """The Joukowsky map C -> E, ``z_e = z_c + lam**2 / z_c`` (paper eq. 4)."""
    return z_c + lam**2 / z_c


def joukowsky_derivative(z_c, lam):
    """``J'(z_c) = 1 - lam**2 / z_c**2``; zero at the plate tips ``z_c = +-lam``."""
    return 1.0 - lam**2 / z_c**2


def joukowsky_inverse(z_e, lam):
    """Inverse Joukowsky map E -> C on the exterior branch (ERRATA 2).

    ``z_c = (z_e + sqrt(z_e - 2 lam) * sqrt(z_e + 2 lam)) / 2`` with principal square roots. The
    product of the two roots has its only cut on the focal segment ``[-2 lam, 2 lam]``, inside
    the ellipse, so the result is continuous over the whole exterior and ``|z_c| >= r`` there
    (``|z_c| >= lam`` inside). Paper eq. 7 with one fixed root would jump across the imaginary
    axis.
    """
    return 0.5 * (z_e + np.sqrt(z_e - 2.0 * lam) * np.sqrt(z_e + 2.0 * lam))


def velocity_eq6(vel_c, z_c, lam):
    """Paper eq. 6: push the C-plane velocity forward, ``vel_e = vel_c * J'(z_c)``."""
    return vel_c * joukowsky_derivative(z_c, lam)


def velocity_exact(vel_c, z_c, lam):
    """Exact conformal image of a flow velocity, ``vel_e = vel_c / conj(J'(z_c))`` (ERRATA 3).

    It differs from :func:`velocity_eq6` by the positive factor ``|J'|**2``: same direction,
    different magnitude (diverging at a plate tip where eq. 6 vanishes).
    """
    return vel_c / np.conj(joukowsky_derivative(z_c, lam))


VELOCITY_MAPS = {"eq6": velocity_eq6, "exact": velocity_exact}


def ellipse_radius_lambda(a, b):
    """Circle-plane radius and Joukowsky constant of an ellipse with semi-axes ``a >= b >= 0``.

    ``r = (a + b)/2`` and ``lam = sqrt(a**2 - b**2)/2`` (ERRATA 5): ``J`` maps ``|z_c| = r`` onto
    the ellipse; ``b = 0`` gives a plate (``lam = r``), ``a = b`` a circle (``lam = 0``).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return 0.5 * (a + b), 0.5 * np.sqrt(np.maximum(a * a - b * b, 0.0))
