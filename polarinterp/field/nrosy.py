"""Face-based N-RoSy fields: a representative angle per face plus a magnitude."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polarinterp.errors import InputError
from polarinterp.limits import is_integer, shown
from polarinterp.mesh import TriMesh

#: Largest N accepted (indices are ``I/N``; the theory holds for any N ≥ 1).
MAX_N = 64


def check_N(N: int) -> int:
    """Return ``N`` as int, or raise :class:`InputError` unless ``1 ≤ N ≤ MAX_N``."""
    whole = is_integer(N) or (isinstance(N, float) and N.is_integer())
    if not whole or not 1 <= int(N) <= MAX_N:  # type: ignore[call-overload]
        raise InputError(f"N must be an integer between 1 and {MAX_N}, got {shown(N)}")
    return int(N)  # type: ignore[call-overload]


def _polar(r: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``r e^{iφ}`` as ``r cos φ + i r sin φ``: numpy's complex ``exp`` computes the same
    ``cos`` and ``sin`` (the same doubles, measured) at twice the cost."""
    out = np.empty(np.shape(phi), dtype=np.complex128)
    out.real = r * np.cos(phi)
    out.imag = r * np.sin(phi)
    return out


@dataclass(frozen=True, eq=False)
class NRoSyField:
    """An N-RoSy field on the faces of a mesh.

    The N directions of face ``f`` are the representative rotated by ``2πk/N`` about
    the face normal, ``k = 0 … N−1``.

    Attributes
    ----------
    N : int
        Symmetry order (1 vector, 2 line, 4 cross field …).
    angles : (|F|,) float
        Angle of the representative in the face basis ``(B1, B2)``, radians.
    magnitudes : (|F|,) float
        Length of the N vectors (1 for unit fields).
    """

    N: int
    angles: np.ndarray
    magnitudes: np.ndarray

    def __post_init__(self) -> None:
        check_N(self.N)
        a = np.asarray(self.angles, dtype=float)
        m = np.asarray(self.magnitudes, dtype=float)
        if a.ndim != 1 or m.shape != a.shape:
            raise InputError(f"angles {a.shape} and magnitudes {m.shape} must both be (|F|,)")
        if not np.all(np.isfinite(a)) or not np.all(np.isfinite(m)):
            raise InputError(
                f"face {int(np.flatnonzero(~np.isfinite(a + m))[0])}: non-finite field"
            )
        object.__setattr__(self, "angles", a)
        object.__setattr__(self, "magnitudes", m)

    @property
    def n_faces(self) -> int:
        return int(self.angles.shape[0])

    @classmethod
    def unit(cls, N: int, angles: np.ndarray) -> NRoSyField:
        """A unit-magnitude field from angles."""
        angles = np.asarray(angles, dtype=float)
        return cls(check_N(N), angles, np.ones_like(angles))

    @classmethod
    def from_vectors(
        cls, mesh: TriMesh, N: int, vectors: np.ndarray, *, source: str | None = None
    ) -> NRoSyField:
        """From a representative vector per face ``(|F|, 3)`` (projected to the face plane).

        Raises :class:`InputError` naming the first face whose vector is zero or
        normal to its face.
        """
        N = check_N(N)
        vec = np.asarray(vectors, dtype=float)
        where = f"{source}: " if source else ""
        if vec.shape != (mesh.n_faces, 3):
            raise InputError(f"{where}field has shape {vec.shape}, expected ({mesh.n_faces}, 3)")
        b1, b2 = mesh.face_bases
        x = np.einsum("ij,ij->i", vec, b1)
        y = np.einsum("ij,ij->i", vec, b2)
        mag = np.hypot(x, y)
        norm = np.linalg.norm(vec, axis=1)
        bad = ~(mag > 1e-12 * np.maximum(norm, 1e-300)) | ~np.isfinite(mag)
        if bad.any():
            f = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"{where}face {f}: field vector is zero, non-finite or normal to the face"
            )
        return cls(N, np.arctan2(y, x), mag)

    @classmethod
    def from_power(cls, N: int, w: np.ndarray) -> NRoSyField:
        """From the power form ``w_f = |u_f| e^{iNφ_f}`` ``(|F|,)`` complex."""
        N = check_N(N)
        w = np.asarray(w, dtype=complex)
        return cls(N, np.angle(w) / N, np.abs(w))

    def complex(self) -> np.ndarray:
        """Representative as complex numbers in the face bases ``(|F|,)``."""
        return _polar(self.magnitudes, self.angles)

    def power(self) -> np.ndarray:
        """Power form ``w_f = |u_f| e^{iNφ_f}`` ``(|F|,)``, invariant under the N-symmetry."""
        return _polar(self.magnitudes, self.N * self.angles)

    def vectors(self, mesh: TriMesh) -> np.ndarray:
        """Representative tangent vectors ``(|F|, 3)`` (with magnitudes)."""
        b1, b2 = mesh.face_bases
        m = self.magnitudes
        out = (m * np.cos(self.angles))[:, None] * b1
        out += (m * np.sin(self.angles))[:, None] * b2
        return out

    def all_vectors(self, mesh: TriMesh) -> np.ndarray:
        """All N vectors per face ``(|F|, N, 3)``, CCW at ``2π/N`` (Directional's order)."""
        b1, b2 = mesh.face_bases
        k = np.arange(self.N) * (2 * np.pi / self.N)
        ang = self.angles[:, None] + k[None, :]
        m = self.magnitudes[:, None, None]
        return m * (
            np.cos(ang)[..., None] * b1[:, None, :] + np.sin(ang)[..., None] * b2[:, None, :]
        )

    def angle_error(self, other: NRoSyField) -> np.ndarray:
        """Per-face angle between two N-RoSy fields up to N-symmetry, in ``[0, π/N]``."""
        if not isinstance(other, NRoSyField):
            raise InputError(f"angle_error compares two NRoSyFields, not {type(other).__name__}")
        if other.N != self.N:
            raise InputError(f"cannot compare an N={self.N} field with an N={other.N} field")
        if np.shape(other.angles) != np.shape(self.angles):
            raise InputError(f"cannot compare a field of {np.shape(self.angles)[0]} faces with "
                             f"one of {np.shape(other.angles)[0]} (fields of two meshes?)")
        d = np.angle(np.exp(1j * self.N * (self.angles - other.angles))) / self.N
        return np.abs(d)
