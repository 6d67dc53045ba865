"""Signed residuals for the Y admission u test: Eq. (1)'s sum as printed (a labelled variant).

The model sums absolute differences everywhere (docs/decisions.md, "Absolute residuals").
With ``ModelConfig.y_residual = "signed"`` the u test that admits a candidate into Y
(and only that test; X admission and the dynamics keep absolute residuals) uses
r_d(o) = Σ_n (A[o + n] − B[n]) per dimension, A = p_new, B = the member, so
m = mean over offsets of G(s − mean_d r_d(o)) (joint reading; per-dimension: the mean
over dimensions of mean over offsets of G(s − r_d(o))). A signed sum is a difference
of window sums, so every member is scored at once from prefix sums
(docs/decisions.md, "Signed Y admission").
"""

from __future__ import annotations

import numpy as np

__all__ = ["signed_admits"]


def signed_admits(
    p: np.ndarray,
    members: np.ndarray,
    *,
    s: float,
    g: int,
    k: int,
    u: float,
    joint: bool,
    use_max: bool,
) -> bool:
    """True when no member has signed m(p, member) > u.

    Args:
        p: candidate [dim, l] (A: it is the longer or equal one).
        members: [n, dim, l_b] ŷ already in Y (l_b ≤ l).
        s, g, k: Eq. (1) parameters of the u test; ``u`` its threshold.
        joint: joint reading (G of the dimension-averaged residual).
        use_max: reduce over offsets by max instead of mean.
    """
    if members.shape[0] == 0:
        return True
    len_a, len_b = p.shape[1], members.shape[2]
    tau = len_a - len_b + k + 1
    offs = np.arange(0, tau, g)
    ca = np.concatenate([np.zeros((p.shape[0], 1)), np.cumsum(p, axis=1)], axis=1)
    cb = np.concatenate([np.zeros((*members.shape[:2], 1)), np.cumsum(members, axis=2)], axis=2)
    eta = np.clip(np.minimum(len_b, len_a - offs), 0, None)  # [offset] overlap
    oc = np.minimum(offs, len_a)
    sa = ca[:, oc + eta] - ca[:, oc]  # [dim, offset] Σ A[o : o + η]
    sb = cb[:, :, eta]  # [n, dim, offset] Σ B[0 : η]
    r = sa[None] - sb  # [n, dim, offset] signed residual
    if joint:
        gv = np.maximum(s - r.mean(axis=1), 0.0)  # [n, offset]
        m = gv.max(axis=1) if use_max else gv.mean(axis=1)
    else:
        gd = np.maximum(s - r, 0.0)  # [n, dim, offset]
        m = (gd.max(axis=2) if use_max else gd.mean(axis=2)).mean(axis=1)
    return not bool((m > u).any())
