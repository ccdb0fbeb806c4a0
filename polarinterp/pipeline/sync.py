r"""Global rotation per frame: the time-chain synchronisation of §9 (eq. 9).

With per-frame unit power forms :math:`w^k_f = e^{iNφ^k_f}` (reference face at 0) and
rotations :math:`z_k = e^{iγ_k}` (the representative turns by :math:`γ_k/N`),

.. math::

    \min_{|z_k| = 1} \sum_{k=1}^{n} \|z_k w^k - z_{k-1} w^{k-1}\|^2,\qquad
    z_0, z_n \text{ aligning frames } 0, n \text{ with the keyframes}.

With :math:`c_k = \langle w^k, w^{k-1}\rangle = |c_k| e^{iφ_k}` and
:math:`δ_k = γ_{k-1} - γ_k + φ_k`, this is
:math:`\max \sum_k |c_k|\cos δ_k` s.t. :math:`\sum_k δ_k = Φ + 2πm`
(:math:`Φ = γ_0 - γ_n + \sum φ_k`, any winding ``m``).

Methods
-------
``"chain"`` (DESIGN.md §4, exact)
    Stationarity equalises :math:`|c_k| \sin δ_k = λ`; at most one link (the weakest)
    may have :math:`\cos δ_k < 0`. For every winding and both branch patterns the
    multiplier is found by bracketing and Brent's method; the best candidate wins.
``"eigen"``
    Singer's spectral relaxation (``polarinterp.backends.sdp_eig``).
``"sdp"``
    The semidefinite relaxation (9) (``polarinterp.backends.sdp_cvxpy``).

Weights: ``"uniform"`` (the paper) or ``"area"`` (each face weighted by its area).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import brentq

from polarinterp.errors import InputError
from polarinterp.mesh import TriMesh

__all__ = ["SyncResult", "chain_objective", "chain_sync_angles", "power_forms", "synchronize"]


@dataclass
class SyncResult:
    """Synchronised frames.

    Attributes
    ----------
    angles : (n+1, |F|) float
        Input angles plus ``γ_k / N``.
    gamma : (n+1,) float
        Power-form rotation ``γ_k`` of every frame (radians).
    objective : float
        ``Σ_k ‖z_k w^k − z_{k−1} w^{k−1}‖²``.
    method : str
    status : str
    solver : str
    """

    angles: np.ndarray
    gamma: np.ndarray
    objective: float
    method: str
    status: str
    solver: str


def _align(w: np.ndarray, target: np.ndarray) -> complex:
    s = complex(np.vdot(w, target))
    return s / abs(s) if abs(s) > 0 else 1.0 + 0j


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
    if weights not in ("uniform", "area"):
        raise InputError(f"sync weights must be 'uniform' or 'area', got {weights!r}")
    wf = np.ones(mesh.n_faces) if weights == "uniform" else np.sqrt(mesh.face_areas)
    W = wf[None, :] * np.exp(1j * N * np.asarray(angles, dtype=float))
    z0 = _align(W[0], wf * np.exp(1j * N * np.asarray(key0, dtype=float)))
    zn = _align(W[-1], wf * np.exp(1j * N * np.asarray(key1, dtype=float)))
    return W, z0, zn


def chain_objective(W: np.ndarray, gamma: np.ndarray) -> float:
    """``Σ_k ‖e^{iγ_k} W^k − e^{iγ_{k-1}} W^{k-1}‖²`` (the objective of eq. 9)."""
    Z = np.exp(1j * np.asarray(gamma, dtype=float))[:, None] * W
    return float((np.abs(np.diff(Z, axis=0)) ** 2).sum())


def chain_sync_angles(c: np.ndarray, gamma0: float, gamma_n: float) -> np.ndarray:
    r"""Exact maximiser of :math:`\sum_k \mathrm{Re}(e^{i(γ_{k-1}-γ_k)} c_k)` with ends fixed.

    Parameters
    ----------
    c : (n,) complex
        Link coefficients :math:`c_k = \langle w^k, w^{k-1}\rangle`.
    gamma0, gamma_n : float
        Fixed end rotations.

    Returns
    -------
    (n+1,) float
        :math:`γ_0 … γ_n` (:math:`γ_n` equal to ``gamma_n`` modulo :math:`2π`).
    """
    n = c.shape[0]
    a = np.abs(c)
    ph = np.angle(c)
    Phi = gamma0 - gamma_n + ph.sum()
    kstar = int(np.argmin(a))
    amin = float(a[kstar])
    best: tuple[float, np.ndarray] | None = None
    if amin <= 1e-14 * max(float(a.max(initial=0.0)), 1e-300):
        delta = np.zeros(n)
        delta[kstar] = Phi
        best = (0.0, delta)
    else:

        def deltas(lam: float, flip: bool) -> np.ndarray:
            d = np.arcsin(np.clip(lam / a, -1.0, 1.0))
            if flip:
                d[kstar] = np.pi - d[kstar]
            return d

        grid = np.linspace(-amin, amin, 2001)
        for flip in (False, True):
            D = np.arcsin(np.clip(grid[:, None] / a[None, :], -1.0, 1.0))
            if flip:
                D[:, kstar] = np.pi - D[:, kstar]
            vals = D.sum(axis=1)
            lo_m = int(np.floor((vals.min() - Phi) / (2 * np.pi))) - 1
            hi_m = int(np.ceil((vals.max() - Phi) / (2 * np.pi))) + 1
            for mwind in range(lo_m, hi_m + 1):
                S = Phi + 2 * np.pi * mwind
                r = vals - S
                for i in np.flatnonzero(np.sign(r[:-1]) * np.sign(r[1:]) <= 0):
                    if r[i] == 0.0:
                        lam = float(grid[i])
                    elif r[i + 1] == 0.0:
                        lam = float(grid[i + 1])
                    else:
                        lam = brentq(
                            lambda x, f=flip, s=S: deltas(x, f).sum() - s,
                            grid[i],
                            grid[i + 1],
                            xtol=1e-15,
                        )
                    d = deltas(lam, flip)
                    val = float((a * np.cos(d)).sum())
                    if best is None or val > best[0] + 1e-13:
                        best = (val, d)
        if best is None:  # unreachable in exact arithmetic; keep the principal guess
            best = (0.0, np.full(n, Phi / n))
    delta = best[1]
    gamma = np.empty(n + 1)
    gamma[0] = gamma0
    for k in range(1, n + 1):
        gamma[k] = gamma[k - 1] + ph[k - 1] - delta[k - 1]
    return gamma


def synchronize(
    mesh: TriMesh,
    N: int,
    angles: np.ndarray,
    key0: np.ndarray,
    key1: np.ndarray,
    *,
    method: Literal["chain", "eigen", "sdp"] = "chain",
    weights: Literal["uniform", "area"] = "uniform",
    sdp_backend: Any | None = None,
) -> SyncResult:
    """Choose every frame's global rotation (§9).

    Parameters
    ----------
    mesh : TriMesh
    N : int
    angles : (n+1, |F|) float
        Reconstructed angles (any per-frame rotation).
    key0, key1 : (|F|,) float
        Keyframe angles; frames 0 and n are rotated onto them.
    method : {"chain", "eigen", "sdp"}
    weights : {"uniform", "area"}
    sdp_backend : SemidefiniteProgram, optional
        Explicit backend for ``"eigen"`` / ``"sdp"``.

    Returns
    -------
    SyncResult
    """
    n = angles.shape[0] - 1
    W, z0, zn = power_forms(mesh, N, angles, key0, key1, weights=weights)
    status, solver = "optimal", method
    if method == "chain":
        c = np.einsum("kf,kf->k", W[1:].conj(), W[:-1])
        gamma = chain_sync_angles(c, float(np.angle(z0)), float(np.angle(zn)))
        solver = "chain-exact"
    elif method in ("eigen", "sdp"):
        from polarinterp.solvers.sdp import chain_synchronization_matrix
        from polarinterp.solvers.status import require_optimal

        backend = sdp_backend
        if backend is None:
            if method == "eigen":
                from polarinterp.backends.sdp_eig import EigenSync

                backend = EigenSync()
            else:
                from polarinterp.backends.sdp_cvxpy import CvxpySDP

                backend = CvxpySDP()
        C = chain_synchronization_matrix(W)
        fixed = {0: z0} if n == 0 else {0: z0, n: zn}
        res = backend.solve(C, fixed=fixed)
        require_optimal(res, "frame synchronisation (§9)", allow_inaccurate=True)
        gamma = np.angle(np.asarray(res.rounded))
        status, solver = str(res.status), str(res.solver)
    else:
        raise InputError(f"unknown synchronizer {method!r} (choose chain, eigen, sdp)")
    obj = chain_objective(W, gamma)
    return SyncResult(angles + gamma[:, None] / N, gamma, obj, method, status, solver)
