"""Helpers the test folders share (fixtures are in tests/conftest.py).

- bags: messages built with rosbags' own types and tiny MCAP files written with mcap's
  own writer (`odom`, `battery`, `twist`, `write_mcap`, `robot_msgs`, `grid_t`), and the
  peer data folder `PEER`;
- the command line in-process: `aapd` (``main``, as the console script runs it) and
  `invoke` (typer's ``CliRunner``);
- the model: `aapd_timeline`, `run_detection`'s timeline;
- metrics: `pooled`, time-pooled Ψ_T, Ψ_F and the median δ_TP of timelines;
- README.md: `readme_block`, a fenced block under a heading, so that the README and the
  test that runs it cannot drift apart.

Tests import it by name (``from helpers import ...``): pytest puts tests/ on the path for
the root conftest.py.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
STORE = get_typestore(Stores.LATEST)
PEER = (ROOT / ".." / "shared" / "data" / "peer").resolve()
EPOCH = 1_600_000_000_000_000_000

Msg = tuple[str, str, int, Any]  # topic, type, log time (ns), message object


def odom(x: float, y: float, theta: float, v: float, omega: float, frame: str = "odom") -> Any:
    """A nav_msgs/Odometry object."""
    t = STORE.types
    hdr = t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](0, 0), frame)
    q = t["geometry_msgs/msg/Quaternion"](0.0, 0.0, np.sin(theta / 2), np.cos(theta / 2))
    pose = t["geometry_msgs/msg/Pose"](t["geometry_msgs/msg/Point"](x, y, 0.0), q)
    vec = t["geometry_msgs/msg/Vector3"]
    tw = t["geometry_msgs/msg/Twist"](vec(v, 0.0, 0.0), vec(0.0, 0.0, omega))
    return t["nav_msgs/msg/Odometry"](
        hdr,
        "base_footprint",
        t["geometry_msgs/msg/PoseWithCovariance"](pose, np.zeros(36)),
        t["geometry_msgs/msg/TwistWithCovariance"](tw, np.zeros(36)),
    )


def battery(voltage: float, current: float, percentage: float, design: float = 1.8) -> Any:
    """A sensor_msgs/BatteryState object."""
    t = STORE.types
    hdr = t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](0, 0), "base")
    return t["sensor_msgs/msg/BatteryState"](
        hdr,
        voltage,
        np.nan,
        current,
        np.nan,
        design,
        design,
        percentage,
        2,
        0,
        3,
        True,
        np.zeros(3, np.float32),
        np.zeros(0, np.float32),
        "",
        "sn",
    )


def twist(vx: float, wz: float) -> Any:
    """A geometry_msgs/Twist object."""
    vec = STORE.types["geometry_msgs/msg/Vector3"]
    return STORE.types["geometry_msgs/msg/Twist"](vec(vx, 0.0, 0.0), vec(0.0, 0.0, wz))


def write_mcap(path: Path, msgs: Sequence[Msg], *, compression: str = "zstd") -> Path:
    """Write messages as a ROS 2 MCAP with mcap's own writer (schemas embedded)."""
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}
    with path.open("wb") as f:
        w = Writer(f, compression=comp[compression], chunk_size=4096)
        w.start(profile="ros2", library="test")
        schemas: dict[str, int] = {}
        chans: dict[tuple[str, str], int] = {}
        for topic, typ, t, obj in msgs:
            if typ not in schemas:
                text = STORE.generate_msgdef(typ, ros_version=2)[0]
                schemas[typ] = w.register_schema(typ, "ros2msg", text.encode())
            if (topic, typ) not in chans:
                chans[(topic, typ)] = w.register_channel(topic, "cdr", schemas[typ])
            data = bytes(STORE.serialize_cdr(obj, typ))
            w.add_message(chans[(topic, typ)], log_time=t, data=data, publish_time=t)
        w.finish()
    return path


def grid_t(n: int, start: int = EPOCH, k0: int = 0) -> list[int]:
    """Log times of n samples on the 6 Hz grid from ``start``."""
    return [start + (k * 10**9) // 6 for k in range(k0, k0 + n)]


def robot_msgs(
    robot: str,
    n: int,
    *,
    k0: int = 0,
    with_battery: bool = True,
    current: float = -0.5,
    pct: float = 0.8,
    values: Callable[[int], tuple[float, float, float, float, float]] | None = None,
) -> list[Msg]:
    """Odometry (+ battery, cmd_vel) messages of one robot at 6 Hz."""
    out: list[Msg] = []
    for k, t in zip(range(k0, k0 + n), grid_t(n, k0=k0), strict=True):
        vals = values(k) if values else (0.1 * k, -0.05 * k, 0.01 * k, 0.2, 0.1)
        out.append((f"/{robot}/odom", "nav_msgs/msg/Odometry", t, odom(*vals)))
        out.append((f"/{robot}/cmd_vel", "geometry_msgs/msg/Twist", t, twist(0.2 * (k % 2), 0.0)))
        if with_battery:
            out.append(
                (
                    f"/{robot}/battery_state",
                    "sensor_msgs/msg/BatteryState",
                    t,
                    battery(11.1, current, pct),
                )
            )
    return out


def aapd(capsys, *argv: object, codes: tuple[int, ...] | None = None) -> tuple[int, str, str]:
    """Run ``aapd argv...`` in-process: (exit status, stdout, stderr).

    A traceback fails the test; with ``codes``, so does an exit status outside them, and
    an exit 2 that is not one ``error: ...`` line.
    """
    from aapd_tools.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    code = int(exc.value.code or 0)
    if codes is not None:
        assert code in codes, (argv, out, err)
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), err
    return code, out, err


def invoke(*args: object) -> Any:
    """Run ``aapd args...`` through typer's ``CliRunner`` (the `click.testing.Result`)."""
    from typer.testing import CliRunner

    from aapd_tools.cli.main import app

    return CliRunner().invoke(app, [str(a) for a in args])


def pooled(timelines: Sequence[pd.DataFrame], channel: str) -> dict[str, float]:
    """Ψ_T and Ψ_F pooled over the timelines' ``channel`` rows (time-weighted, as
    `aapd_tools.model.metrics` pools them) and the median δ of the true-positive onsets."""
    from aapd_tools.model.metrics import compute_metrics

    rows = []
    deltas: list[float] = []
    for tl in timelines:
        m = compute_metrics(tl[tl["channel"] == channel].reset_index(drop=True))
        rows.append(m.rows)
        o = m.onsets
        deltas.extend(o.loc[o["tp"].astype(bool), "delta"].tolist())
    r = pd.concat(rows)
    return {
        "psi_t": r["time_tp_s"].sum() / r["time_faulty_s"].sum(),
        "psi_f": r["time_fp_s"].sum() / r["time_healthy_s"].sum(),
        "delta_tp": float(np.median(deltas)) if deltas else float("nan"),
    }


def aapd_timeline(table: pd.DataFrame, *args: Any, **kw: Any) -> pd.DataFrame:
    """The AAPD detections timeline of a telemetry table: `run_detection`'s arguments,
    its ``timeline`` (the model's own tests; a library user calls ``make_detector``)."""
    from aapd_tools.model.detect import run_detection

    return run_detection(table, *args, candidates=False, **kw).timeline


def readme_block(heading: str, lang: str = "bash") -> str:
    """The first ```{lang} block under the README heading ``heading`` (``## ...``)."""
    lines = README.read_text(encoding="utf-8").splitlines()
    start = lines.index(heading)
    block: list[str] = []
    inside = False
    for line in lines[start + 1 :]:
        if not inside and line.startswith("## "):
            break
        if not inside and line.strip() == f"```{lang}":
            inside = True
            continue
        if inside and line.strip() == "```":
            return "\n".join(block) + "\n"
        if inside:
            block.append(line)
    msg = f"README.md: no ```{lang} block under {heading!r}"
    raise AssertionError(msg)
