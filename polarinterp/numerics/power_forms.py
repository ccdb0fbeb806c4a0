r"""The power forms of §9 and the time chain of the synchronisation (eq. 9).

A frame's unit power form is :math:`w^k_f = s_f e^{iNφ^k_f}` (face weights
:math:`s_f = 1`, or :math:`\sqrt{A_f}` with area weights). The synchroniser picks one
rotation :math:`z_k = e^{iγ_k}` per frame minimising

.. math::

    \sum_{k=1}^{n} \|z_k w^k - z_{k-1} w^{k-1}\|^2 = \text{const} - z^* C z,

with :math:`C` Hermitian and tridiagonal and :math:`z_0, z_n` aligning the end frames
with the keyframes. The runner builds :class:`~polarinterp.stages.SynchronizationProblem`
block by block of frames (:func:`face_weights`, :func:`vector_power_forms` of the
reconstructed unit vectors — :func:`unit_power_forms` of their angles to rounding —,
:func:`chain_links`, then :func:`chain_matrix` and :func:`end_rotation`), never holding a
whole sequence; :func:`power_forms` and :func:`chain_synchronization_matrix` are the
one-shot forms of the same pieces for whole ``(n+1, |F|)`` arrays (the Python user's,
and the tests' reference). The synchronisers solve it
(``polarinterp/plugins/synchronizer.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "chain_links",
    "chain_matrix",
    "chain_synchronization_matrix",
    "end_rotation",
    "face_weights",
    "power_forms",
    "unit_power_forms",
    "vector_power_forms",
]


def _align(w: np.ndarray, target: np.ndarray) -> complex:
    s = complex(np.vdot(w, target))
    return s / abs(s) if abs(s) > 0 else 1.0 + 0j


def face_weights(mesh: TriMesh, weights: str = "uniform") -> np.ndarray | None:
    """``(|F|,)`` face weights of the power forms: ``√area``, or ``None`` for uniform
    weights (all ones: the product is skipped)."""
    if weights not in ("uniform", "area"):
        raise InputError(f"sync weights must be 'uniform' or 'area', got {weights!r}")
    return None if weights == "uniform" else np.sqrt(mesh.face_areas)


def unit_power_forms(wf: np.ndarray | None, N: int, angles: np.ndarray) -> np.ndarray:
    """``(k, |F|)`` weighted unit power forms ``w_f e^{iNφ^k_f}`` of ``k`` frames
    (``wf`` ``None``: unit weights)."""
    W = np.exp(1j * N * np.asarray(angles, dtype=float))
    if wf is not None:
        W *= wf[None, :]
    return W


def vector_power_forms(wf: np.ndarray | None, N: int, vectors: np.ndarray) -> np.ndarray:
    r"""``(k, |F|)`` weighted power forms ``w_f v_f^N`` of unit vectors ``v`` ``(k, |F|)``.

    For ``|v| = 1``, :math:`v^N = e^{iN\arg v}`: :func:`unit_power_forms` of
    ``np.angle(vectors)`` without a second complex exponential, by repeated squaring
    (``⌊log2 N⌋`` squarings and at most as many products). It differs from the
    exponential form by rounding only (a few ulp per product: ≤ 2e-15 for ``N = 4``;
    ``tests/test_frame_glue.py``). ``vectors`` is not modified.
    """
    N = int(N)
    if N < 1:
        raise InputError(f"power forms: N must be >= 1, got {N}")
    v = np.asarray(vectors, dtype=np.complex128)
    W = None
    base = v
    while True:
        if N & 1:
            if W is None:  # the last bit's power needs no copy unless it is v itself
                W = base.copy() if base is v or N > 1 else base
            else:
                np.multiply(W, base, out=W)
        N >>= 1
        if not N:
            break
        base = np.multiply(base, base) if base is v else np.multiply(base, base, out=base)
    if wf is not None:
        W *= wf[None, :]
    return W


def end_rotation(W_row: np.ndarray, wf: np.ndarray | None, N: int, key: np.ndarray) -> complex:
    """The unit rotation taking one frame's power form ``W_row`` onto a keyframe's angles."""
    t = np.exp(1j * N * np.asarray(key, dtype=float))
    return _align(W_row, t if wf is None else wf * t)


LINK_ROWS = 4
"""Links :func:`chain_links` sums per pass (rows of its two buffers, ``|F|`` each)."""


def chain_links(W: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    r"""The links :math:`c_k = \langle w^k, w^{k-1}\rangle` within a block of frames.

    Parameters
    ----------
    W : (k, |F|) complex
        Consecutive frames' power forms.
    previous : (|F|,) complex, optional
        The frame before the block (its link to ``W[0]`` comes first).

    Returns
    -------
    (k − 1,) or (k,) complex
        What :func:`chain_synchronization_matrix` puts below the diagonal; the blocks of
        a sequence, concatenated, give the whole sequence's links.
    """
    W = np.asarray(W)
    k, nF = W.shape
    n_links = k - 1 if previous is None else k
    dtype = W.dtype if previous is None else np.result_type(W.dtype, previous.dtype)
    out = np.empty(max(n_links, 0), dtype=dtype)

    def row(i: int) -> np.ndarray:  # row i of the sequence ``[previous; W]``
        return W[i] if previous is None else (previous if i == 0 else W[i - 1])

    if n_links <= 0:
        return out
    # ``einsum("kf,kf->k", V[1:].conj(), V[:-1])`` of the whole sequence ``V``, LINK_ROWS
    # links at a time through two small buffers (no copy of the block conjugated or
    # concatenated: those temporaries page-faulted 0.08 s per 100k-face run). einsum sums
    # each of two rows or more over f in order, so these are the whole sequence's bits
    # however it is cut; a single link goes through two rows as well (its own
    # contiguous loop sums in another order: other bits from a few thousand faces on)
    rows = max(2, min(LINK_ROWS, n_links))
    a = np.empty((rows, nF), dtype=dtype)
    b = np.empty((rows, nF), dtype=dtype)
    if n_links == 1:
        np.conjugate(row(1), out=a[0])
        b[0] = row(0)
        a[1], b[1] = a[0], b[0]
        return np.einsum("kf,kf->k", a[:2], b[:2])[:1].copy()
    s = 0
    while s < n_links:
        c = min(rows, n_links - s)
        if c == 1:  # never one row alone: step back and take two
            s, c = s - 1, 2
        for j in range(c):
            np.conjugate(row(s + 1 + j), out=a[j])
            b[j] = row(s + j)
        np.einsum("kf,kf->k", a[:c], b[:c], out=out[s : s + c])
        s += c
    return out


def chain_matrix(c: np.ndarray) -> NDArray[np.complex128]:
    """The Hermitian tridiagonal ``C`` (zero diagonal) with the links ``c`` below it."""
    c = np.asarray(c, dtype=np.complex128)
    n = c.shape[0] + 1
    C = np.zeros((n, n), dtype=np.complex128)
    k = np.arange(1, n)
    C[k, k - 1] = c
    C[k - 1, k] = c.conj()
    return C


def power_forms(
    mesh: TriMesh,
    N: int,
    angles: np.ndarray,
    key0: np.ndarray,
    key1: np.ndarray,
    *,
    weights: str = "uniform",
) -> tuple[np.ndarray, complex, complex]:
    """The (weighted) unit power forms of eq. 9 and the rotations fixing the end frames.

    Parameters
    ----------
    mesh : TriMesh
    N : int
    angles : (n+1, |F|) float
        Reconstructed angles (any per-frame rotation).
    key0, key1 : (|F|,) float
        Keyframe angles.
    weights : {"uniform", "area"}

    Returns
    -------
    W : (n+1, |F|) complex
        ``w_f e^{iNφ^k_f}`` (``w_f = 1`` or ``√area``).
    z0, zn : complex
        Unit rotations of frames 0 and n onto the keyframes.
    """
    wf = face_weights(mesh, weights)
    W = unit_power_forms(wf, N, angles)
    return W, end_rotation(W[0], wf, N, key0), end_rotation(W[-1], wf, N, key1)


def chain_synchronization_matrix(fields: ArrayLike) -> NDArray[np.complex128]:
    r"""``C`` of the time-chain synchronisation of §9.

    For per-frame face fields :math:`v^k \in \mathbb{C}^{|F|}` (``k = 0..n-1``; use
    the power form :math:`u^N` for N-RoSy fields),

    .. math::

        \sum_k \|z_k v^k - z_{k-1} v^{k-1}\|^2 = \text{const} - z^* C z,\qquad
        C_{k,k-1} = \langle v^k, v^{k-1}\rangle = \sum_f \overline{v^k_f}\, v^{k-1}_f,

    :math:`C_{k-1,k} = \overline{C_{k,k-1}}`, zero elsewhere.

    Parameters
    ----------
    fields : array_like of complex, shape (n, nF)

    Returns
    -------
    C : ndarray of complex, shape (n, n)
        Hermitian, tridiagonal with zero diagonal.
    """
    Vk = np.asarray(fields, dtype=np.complex128)
    if Vk.ndim != 2:
        raise InputError(f"chain synchronisation: fields must be (n, nF), got {Vk.shape}")
    return chain_matrix(chain_links(Vk))
