"""Controller strategies of Algorithms alg_fo (GPF) and alg_fo_2 (LPF), over batch arrays.

Every function works on arrays of shape [rep, robot] (and [rep, robot, robot] for pairs)
so all replicates of a batch step together. The engine (`aapd_tools.sim.engine`) picks
the state by the algorithms' priority order and calls these for the wheel commands.

Choices the paper leaves open (DESIGN.md §7), all parameters of `Scenario`:

- Obstacle sensing: the nearest object surface (other robots: centre distance minus the
  body radius; walls and the enclosure: the closest wall point) inside a frontal sector
  of ± ``avoid_cone_deg`` and within ``avoid_distance`` triggers "avoid".
- Avoidance manoeuvre: turn in place at ``turn_effort``, away from the side the sensed
  objects lie on (direction chosen when the manoeuvre starts and kept until clear),
  then drive straight ``avoid_commit_s`` before the other behaviours resume.
- Exploration: GPF "move forwards" is straight driving (both wheels at full effort);
  LPF "random explore" adds random turns in place (Poisson starts at
  ``explore_turn_rate_hz``, lasting U(0, ``explore_turn_max_s``) s, random side).
- Approach / return: a proportional heading controller (`heading_command`); return
  heads straight down into the base, in the constrained arena through the nearest
  corridor (`return_target`).
- LPF network chain (`lpf_network`): the base is the root node: a robot whose distance
  to the base edge (y − 2 m, ≤ 0 inside) is within its reach min(r_i, ``lpf_link_m``)
  is networked; a robot joins when it lies within min(r_j, ``lpf_link_m``) of a
  networked robot j (within the previous node's sensing range and the algorithm's
  3 m). Robots that cannot localise wait.
"""

from __future__ import annotations

import numpy as np

from aapd_tools.sim.arena import Arena

__all__ = [
    "boundary_obstacles",
    "heading_command",
    "lpf_network",
    "return_target",
    "wrap",
]

HALF_PI = np.pi / 2


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def heading_command(
    err: np.ndarray, *, gain: float, turn_effort: float, turn_above: float = np.pi / 3
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel efforts (u_l, u_r) in [−1, 1] that steer towards a heading.

    Turn in place (±``turn_effort``) while |err| > ``turn_above``; otherwise drive at full
    effort with a proportional differential u_{l,r} = 1 ∓ gain·err, clipped to [−1, 1].

    Args:
        err: heading error (target − heading) wrapped to [−π, π), rad, [rep, robot].
        gain: proportional gain (1/rad).
        turn_effort: effort of the in-place turn.
        turn_above: error (rad) above which the robot turns in place.
    """
    spin = np.abs(err) > turn_above
    turn = np.where(err >= 0, turn_effort, -turn_effort)
    ul = np.where(spin, -turn, np.clip(1.0 - gain * err, -1.0, 1.0))
    ur = np.where(spin, turn, np.clip(1.0 + gain * err, -1.0, 1.0))
    return ul, ur


def return_target(x: np.ndarray, y: np.ndarray, arena: Arena) -> tuple[np.ndarray, np.ndarray]:
    """Waypoint (m) of a robot returning to base, [rep, robot] each.

    Empty arena: straight down, (x, base_y/2). Constrained arena: above the corridors
    and more than 0.5 m off the nearest corridor's centre line, go to its mouth
    (x_c, top + 0.5); otherwise down the corridor centre line to (x_c, base_y/2); below
    the corridors straight down.
    """
    ty_base = arena.base_y_m / 2
    if not arena.corridors_x:
        return x, np.full_like(y, ty_base)
    cx = np.asarray(arena.corridors_x)
    xc = cx[np.abs(x[..., None] - cx).argmin(-1)]  # [rep, robot]
    bottom, top = arena.corridor_y
    above = y > top
    off = np.abs(x - xc) > 0.5
    tx = np.where(y > bottom - 0.25, xc, x)
    ty = np.where(above & off, top + 0.5, ty_base)
    return tx, ty


def boundary_obstacles(x: np.ndarray, y: np.ndarray, arena: Arena) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (m) of the enclosure's four walls and every inner wall.

    Returns:
        (px, py), each [rep, robot, 4 + W]: west, east, south, north, then the walls.
    """
    walls = arena.wall_array  # [W, 4]
    size = arena.size_m
    shape = (*x.shape, 4 + len(walls))
    px = np.empty(shape)
    py = np.empty(shape)
    px[..., 0] = 0.0
    px[..., 1] = size
    px[..., 2] = x
    px[..., 3] = x
    py[..., 0] = y
    py[..., 1] = y
    py[..., 2] = 0.0
    py[..., 3] = size
    if len(walls):
        px[..., 4:] = np.clip(x[..., None], walls[:, 0], walls[:, 2])
        py[..., 4:] = np.clip(y[..., None], walls[:, 1], walls[:, 3])
    return px, py


def lpf_network(
    dist: np.ndarray, reach: np.ndarray, roots: np.ndarray, alive: np.ndarray
) -> np.ndarray:
    """Which robots can localise through a chain of robots to the base (LPF).

    Args:
        dist: pairwise distances (m), [rep, robot, robot], inf on the diagonal.
        reach: each node's link reach min(r_j, lpf_link_m) (m), [rep, robot].
        roots: robots in the base (always networked), [rep, robot].
        alive: robots with power (only they relay or join), [rep, robot].

    Returns:
        Networked mask, [rep, robot].
    """
    adj = dist <= reach[:, :, None]  # [rep, j, i]: i lies within node j's reach
    adj &= alive[:, :, None]
    net = roots & alive
    for _ in range(dist.shape[-1]):
        new = (net[:, :, None] & adj).any(axis=1) | net
        new &= alive
        if np.array_equal(new, net):
            break
        net = new
    return net
