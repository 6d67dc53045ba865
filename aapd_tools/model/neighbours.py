"""Whose W enters a robot's suppression sum (Eq. (2)): the ``suppression_scope``.

The paper sums over all N − 1 others (global communication; ``"all"``, the default).
Two labelled variants model a swarm that talks locally (docs/decisions.md, "Local
suppression scope"), both from the robots' x, y at the computation sample:

- ``"range"``: the others within ``comm_range_m`` metres (distance ≤ the range);
- ``"nearest"``: the ``k_nearest`` closest others (all of them when fewer qualify);
  a tie at the k-th distance goes to the lower robot index.

Either way the candidates are the robots whose W would enter the paper's sum (present,
full W, moving under LPF); a robot whose position is unknown (NaN) neither suppresses
nor, without a position of its own, is suppressed by anyone. The chosen others keep
robot-index order, so ``"range"`` with an infinite range and ``"nearest"`` with
k ≥ N − 1 give the default's lists, hence its results, exactly.
"""

from __future__ import annotations

import numpy as np

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.vocab import Scope

__all__ = ["suppressors"]


def suppressors(
    comp: np.ndarray, full: np.ndarray, xy: np.ndarray | None, config: ModelConfig
) -> np.ndarray:
    """Which candidate others suppress each computing robot.

    Args:
        comp: [C] int, indices of the computing robots.
        full: [F] int, increasing indices of the candidate others (full W).
        xy: [robot, 2] positions (m) at the computation sample; needed unless the scope
            is "all".
        config: gives ``suppression_scope``, ``comm_range_m``, ``k_nearest``.

    Returns:
        [C, F] bool: ``full[j]`` enters robot ``comp[i]``'s sum (never itself).

    Raises:
        ModelError: a local scope without positions.
    """
    mask = full[None, :] != comp[:, None]
    scope = config.suppression_scope
    if scope == Scope.all or comp.size == 0 or full.size == 0:
        return mask
    if xy is None:
        msg = f"suppression_scope = {scope!r} needs the robots' positions"
        raise ModelError(msg)
    delta = xy[full][None, :, :] - xy[comp][:, None, :]  # [C, F, 2]
    dist = np.hypot(delta[..., 0], delta[..., 1])  # [C, F]; NaN where unknown
    known = mask & ~np.isnan(dist)
    if scope == Scope.range:
        with np.errstate(invalid="ignore"):
            return known & (dist <= config.comm_range_m)
    k = config.k_nearest
    if k >= full.size:
        return known
    key = np.where(known, dist, np.inf)
    order = np.argsort(key, axis=1, kind="stable")[:, :k]  # ties: lower index first
    chosen = np.zeros_like(mask)
    np.put_along_axis(chosen, order, True, axis=1)
    return chosen & known
