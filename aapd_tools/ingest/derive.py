"""v and ω of a pose-only robot (PoseStamped, PoseWithCovarianceStamped), by differencing.

A drone or a motion-capture target publishes where it is, not how fast it goes. On the
grid rows (`aapd_tools.ingest.columns.RobotBuilder`), each coordinate is first
interpolated linearly between the pose samples at the row's time (not held: holding a
10-20 Hz pose onto 6 Hz rows makes steps that a difference turns into spikes), then
differenced over a centred window of ±`HALF_S` (a 1 s baseline): the speed is the 3-D
distance travelled over it divided by its duration, signed by the heading (negative
when the robot moves backwards in the plane), and ω the unwrapped heading's change over
the same baseline. With position noise σ the speed's noise is ≈ √2·σ / 1 s (5 mm of
pose noise: 7 mm/s), against ≈ 8.5·σ for a one-row difference at 6 Hz. Rows near
either end, or next to a gap, use the part of the window that exists (one-sided).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HALF_S", "twist_from_pose"]

#: Half the centred difference's baseline (s).
HALF_S = 0.5


def _interp(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return np.interp(grid.astype(np.float64), t.astype(np.float64), values.astype(np.float64))


def twist_from_pose(
    t_ns: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray | None,
    theta: np.ndarray,
    grid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(v, ω) on ``grid`` (ns, increasing) from pose samples at ``t_ns`` (module docstring).

    ``z`` None: a planar pose (the speed is then 2-D).
    """
    if grid.size == 0 or t_ns.size == 0:
        return np.zeros(grid.size), np.zeros(grid.size)
    gx, gy = _interp(t_ns, x, grid), _interp(t_ns, y, grid)
    gz = _interp(t_ns, z, grid) if z is not None else np.zeros(grid.size)
    heading = _interp(t_ns, np.unwrap(theta.astype(np.float64)), grid)
    g = grid.astype(np.float64)
    half = HALF_S * 1e9
    hi = np.searchsorted(g, g + half, side="right") - 1  # [m] latest row within +HALF_S
    lo = np.searchsorted(g, g - half, side="left")  # earliest row within −HALF_S
    dt = (g[hi] - g[lo]) / 1e9
    ok = dt > 0
    dx, dy, dz = gx[hi] - gx[lo], gy[hi] - gy[lo], gz[hi] - gz[lo]
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    forward = dx * np.cos(heading) + dy * np.sin(heading)
    sign = np.where(forward < 0, -1.0, 1.0)
    safe = np.where(ok, dt, 1.0)
    v = np.where(ok, sign * dist / safe, 0.0)
    omega = np.where(ok, (heading[hi] - heading[lo]) / safe, 0.0)
    return v, omega
