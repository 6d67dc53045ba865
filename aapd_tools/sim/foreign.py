"""Recordings of robots this project was never built for (test and example inputs).

Not the paper's simulator (`aapd_tools.sim.engine`): small kinematic swarms written
straight to ROS 2 MCAP with mcap's writer and rosbags' serialiser, each with a known
fault, for the channel files (`aapd_tools.channels`) and the pose-only ingest:

- `write_skid_steer`: N four-wheel skid-steer rovers, ``/<robot>/odom`` (Odometry,
  10 Hz), ``/<robot>/cmd_vel`` (Twist, 10 Hz), ``/<robot>/joint_states`` (JointState,
  4 wheels ``front_left``, ``rear_left``, ``front_right``, ``rear_right``, velocity +
  effort, 10 Hz), ``/<robot>/battery_volts``
  (std_msgs/Float32, 1 Hz), ``/<robot>/wheel_health`` (Float32 ground truth: 1 healthy,
  falling as the worn wheel's friction grows). From ``fault_s`` on, robot ``worn``'s
  ``wheel`` bearing wears: its effort rises for the same speed (friction × (1 + wear),
  wear growing linearly to ``wear_max`` at the end).
- `write_drones`: N quadrotors with only ``/<robot>/pose`` (PoseStamped, 3-D, 20 Hz);
  from ``fault_s`` on, drone ``slow`` flies at ``slow_factor`` of its commanded speed.

Every draw comes from one seeded numpy Generator: the same arguments, the same bytes.
``python -m aapd_tools.sim.foreign skid OUT.mcap`` (or ``drones``) writes one.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["WHEELS", "write_drones", "write_skid_steer"]

WHEELS = ("front_left", "rear_left", "front_right", "rear_right")
_EPOCH = 1_700_000_000_000_000_000


def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.LATEST)


class _Bag:
    """An MCAP written message by message (mcap's writer, rosbags' CDR)."""

    def __init__(self, path: Path) -> None:
        from mcap.writer import CompressionType, Writer

        self.store = _store()
        self.f = Path(path).open("wb")
        self.w = Writer(self.f, compression=CompressionType.ZSTD)
        self.w.start(profile="ros2", library="aapd-tools foreign")
        self.schemas: dict[str, int] = {}
        self.chans: dict[str, int] = {}
        self.msgs: list[tuple[int, str, str, Any]] = []

    def add(self, topic: str, typ: str, t_ns: int, obj: Any) -> None:
        self.msgs.append((t_ns, topic, typ, obj))

    def close(self) -> None:
        self.msgs.sort(key=lambda m: (m[0], m[1]))
        for t, topic, typ, obj in self.msgs:
            if typ not in self.schemas:
                text = self.store.generate_msgdef(typ, ros_version=2)[0]
                self.schemas[typ] = self.w.register_schema(typ, "ros2msg", text.encode())
            if topic not in self.chans:
                self.chans[topic] = self.w.register_channel(topic, "cdr", self.schemas[typ])
            data = bytes(self.store.serialize_cdr(obj, typ))
            self.w.add_message(self.chans[topic], log_time=t, data=data, publish_time=t)
        self.w.finish()
        self.f.close()


def _quat(t: Any, yaw: float) -> Any:
    return t["geometry_msgs/msg/Quaternion"](0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))


def _header(t: Any, t_ns: int, frame: str) -> Any:
    stamp = t["builtin_interfaces/msg/Time"](int(t_ns // 10**9), int(t_ns % 10**9))
    return t["std_msgs/msg/Header"](stamp, frame)


def _commands(rng: np.random.Generator, n: int, dt: float, v_max: float, w_max: float):
    """A patrol's commands [n] v, ω: cruise at 0.8·v_max (±5 % per robot), a turn of
    2-4 s (|ω| up to w_max) every 8-20 s, a stop of 3-6 s now and then (one in ten)."""
    v = np.zeros(n)
    w = np.zeros(n)
    cruise = 0.8 * v_max * rng.uniform(0.95, 1.05)
    k = 0
    while k < n:
        m = int(rng.uniform(8.0, 20.0) / dt)
        v[k : k + m] = cruise
        k += m
        m = int(rng.uniform(2.0, 4.0) / dt)
        if rng.random() < 0.1:
            v[k : k + m], w[k : k + m] = 0.0, 0.0
        else:
            v[k : k + m] = 0.5 * cruise
            w[k : k + m] = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.0) * w_max
        k += m
    return v[:n], w[:n]


def _lag(cmd: np.ndarray, alpha: float) -> np.ndarray:
    out = np.empty_like(cmd)
    acc = 0.0
    for i, c in enumerate(cmd.tolist()):
        acc += alpha * (c - acc)
        out[i] = acc
    return out


def write_skid_steer(
    path: Path | str,
    *,
    n_robots: int = 6,
    duration_s: float = 600.0,
    worn: int | None = 2,
    wheel: int = 1,
    fault_s: float = 240.0,
    wear_max: float = 1.5,
    seed: int = 7,
    prefix: str = "rover",
    start_ns: int = _EPOCH,
    step: bool = False,
    rate_hz: float = 10.0,
    effort_noise: float = 0.3,
    parked: tuple[int, float, float] | None = None,
) -> Path:
    """A skid-steer swarm with one worn wheel bearing (module docstring).

    Args:
        path: the MCAP to write.
        n_robots: rovers ``<prefix>_1`` ... ``<prefix>_N``.
        duration_s: length (s).
        worn: index (0-based) of the rover whose bearing wears (None: all healthy).
        wheel: which wheel (index into `WHEELS`).
        fault_s: when the wear begins (s).
        wear_max: extra friction at the end (1.5: 2.5× the healthy friction).
        seed: the Generator's seed.
        prefix: robot name prefix.
        start_ns: the clock at the recording's start (ns since the Unix epoch).
        step: the wear jumps to ``wear_max`` at ``fault_s`` (default: grows linearly).
        rate_hz: Odometry and JointState rate (the Float32 topics at a tenth of it).
        effort_noise: the efforts' Gaussian noise (N·m).
        parked: (rover index, from s, to s): that rover stands still meanwhile (a
            charging stop; healthy).
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = int(duration_s / dt)
    bag = _Bag(Path(path))
    t = bag.store.types
    track, radius = 0.55, 0.165  # m
    for r in range(n_robots):
        name = f"{prefix}_{r + 1}"
        mass = 50.0 * rng.uniform(0.95, 1.05)
        fric = 2.0 * rng.uniform(0.95, 1.05)  # N·m per wheel (Coulomb)
        visc = 0.8 * rng.uniform(0.95, 1.05)  # N·m per rad/s
        vc, wc = _commands(rng, n, dt, 1.0, 0.6)
        if parked is not None and parked[0] == r:
            still = (np.arange(n) * dt >= parked[1]) & (np.arange(n) * dt < parked[2])
            vc[still], wc[still] = 0.0, 0.0
        v = _lag(vc, 0.25) + rng.normal(0.0, 0.01, n)
        w = _lag(wc, 0.25) + rng.normal(0.0, 0.01, n)
        acc = np.gradient(v, dt)
        theta = np.cumsum(w) * dt
        x = np.cumsum(v * np.cos(theta)) * dt
        y = np.cumsum(v * np.sin(theta)) * dt
        time = np.arange(n) * dt
        wear = np.zeros(n)
        if worn == r:
            on = time >= fault_s
            grow = (time[on] - fault_s) / max(duration_s - fault_s, dt)
            wear[on] = wear_max if step else wear_max * grow
        left = (v - w * track / 2) / radius
        right = (v + w * track / 2) / radius
        volts = 25.2 - 0.004 * time + rng.normal(0.0, 0.02, n)
        for k in range(n):
            tn = start_ns + round(time[k] * 1e9)
            q = _quat(t, theta[k])
            pose = t["geometry_msgs/msg/Pose"](t["geometry_msgs/msg/Point"](x[k], y[k], 0.0), q)
            vec = t["geometry_msgs/msg/Vector3"]
            tw = t["geometry_msgs/msg/Twist"](vec(v[k], 0.0, 0.0), vec(0.0, 0.0, w[k]))
            bag.add(f"/{name}/odom", "nav_msgs/msg/Odometry", tn, t["nav_msgs/msg/Odometry"](
                _header(t, tn, "odom"), "base_link",
                t["geometry_msgs/msg/PoseWithCovariance"](pose, np.zeros(36)),
                t["geometry_msgs/msg/TwistWithCovariance"](tw, np.zeros(36))))
            speeds = np.array([left[k], left[k], right[k], right[k]])
            f = np.full(4, fric)
            f[wheel] *= 1.0 + wear[k]
            vs = np.full(4, visc)
            vs[wheel] *= 1.0 + wear[k]
            moving = np.abs(speeds) > 0.05
            effort = (f * np.tanh(speeds / 0.05) * moving + vs * speeds
                      + mass * acc[k] * radius / 4 + 3.0 * abs(w[k]) * np.sign(speeds)
                      + rng.normal(0.0, effort_noise, 4))  # fmt: skip
            bag.add(f"/{name}/cmd_vel", "geometry_msgs/msg/Twist", tn,
                    t["geometry_msgs/msg/Twist"](vec(vc[k], 0.0, 0.0), vec(0.0, 0.0, wc[k])))
            bag.add(f"/{name}/joint_states", "sensor_msgs/msg/JointState", tn,
                    t["sensor_msgs/msg/JointState"](_header(t, tn, ""), list(WHEELS),
                                                    np.cumsum(speeds) * 0.0, speeds, effort))
            if k % 10 == 0:  # a tenth of the rate
                bag.add(f"/{name}/battery_volts", "std_msgs/msg/Float32", tn,
                        t["std_msgs/msg/Float32"](float(volts[k])))
                bag.add(f"/{name}/wheel_health", "std_msgs/msg/Float32", tn,
                        t["std_msgs/msg/Float32"](float(1.0 / (1.0 + wear[k]))))
    bag.close()
    return Path(path)


def write_drones(
    path: Path | str,
    *,
    n_robots: int = 6,
    duration_s: float = 600.0,
    slow: int | None = 3,
    fault_s: float = 240.0,
    slow_factor: float = 0.5,
    seed: int = 11,
    prefix: str = "drone",
    rate_hz: float = 20.0,
    noise_m: float = 0.005,
    hot: int | None = None,
) -> Path:
    """A pose-only quadrotor swarm, one drone slowed from ``fault_s`` (module docstring).

    ``hot``: also publish ``/<robot>/motor_temp`` (std_msgs/Float32, 2 Hz: 35 °C plus
    10 °C per 0.2 m/s of speed, a per-drone offset and noise), drone ``hot``'s rising
    by 8 °C from ``fault_s`` to the end.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = int(duration_s / dt)
    bag = _Bag(Path(path))
    t = bag.store.types
    for r in range(n_robots):
        name = f"{prefix}_{r + 1}"
        vc, wc = _commands(rng, n, dt, 0.2, 0.5)
        time = np.arange(n) * dt
        if slow == r:
            vc = np.where(time >= fault_s, vc * slow_factor, vc)
        v = _lag(vc, 0.1)
        w = _lag(wc, 0.1)
        theta = np.cumsum(w) * dt
        x = np.cumsum(v * np.cos(theta)) * dt + rng.normal(0.0, noise_m, n)
        y = np.cumsum(v * np.sin(theta)) * dt + rng.normal(0.0, noise_m, n)
        z = 2.0 + 0.3 * np.sin(time / 20.0 + r) + rng.normal(0.0, noise_m, n)
        temp = 35.0 + 10.0 * v / 0.2 + rng.normal(0.0, 0.5) + rng.normal(0.0, 0.3, n)
        if hot == r:
            temp += 8.0 * np.clip((time - fault_s) / max(duration_s - fault_s, dt), 0.0, 1.0)
        every = max(round(rate_hz / 2), 1)
        for k in range(n):
            tn = _EPOCH + round(time[k] * 1e9)
            q = _quat(t, theta[k])
            pose = t["geometry_msgs/msg/Pose"](t["geometry_msgs/msg/Point"](x[k], y[k], z[k]), q)
            if hot is not None and k % every == 0:
                bag.add(f"/{name}/motor_temp", "std_msgs/msg/Float32", tn,
                        t["std_msgs/msg/Float32"](float(temp[k])))
            bag.add(f"/{name}/pose", "geometry_msgs/msg/PoseStamped", tn,
                    t["geometry_msgs/msg/PoseStamped"](_header(t, tn, "map"), pose))
    bag.close()
    return Path(path)


def main(argv: list[str]) -> int:
    """``python -m aapd_tools.sim.foreign skid|drones OUT.mcap``."""
    if len(argv) != 2 or argv[0] not in ("skid", "drones"):
        print("usage: python -m aapd_tools.sim.foreign skid|drones OUT.mcap", file=sys.stderr)
        return 2
    (write_skid_steer if argv[0] == "skid" else write_drones)(argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
