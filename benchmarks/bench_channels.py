"""Channel file speed (issue 26): a 4-field JointState channel beside odometry.

Writes a skid-steer recording (`aapd_tools.sim.foreign.write_skid_steer`, ``--robots``
N, ``--duration`` s; Odometry and JointState at 10 Hz, Float32 at 1 Hz), then times, in
one run (best of ``--repeats``, CPU time of this process: steadier on shared cores):

- ingest with the minimal channel file (four ``effort[i]``) beside rosbags' AnyReader
  iterating and deserialising every message (nothing else): the ratio must be ≥ 5;
- ``aapd detect``'s work (`detect_files`: read, model, write) with the channel file
  beside without it: the ratio must be ≤ 2; and the model alone (motor + the four
  fields beside motor only), for the record.

Run: ``python benchmarks/bench_channels.py [--robots N] [--duration S] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

MINIMAL = """
[channels.wheel_effort]
topic = "/{robot}/joint_states"
fields = ["effort[0]", "effort[1]", "effort[2]", "effort[3]"]
"""


def _cpu(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    from rosbags.highlevel import AnyReader

    from aapd_tools.channels import channels_from_dict
    from aapd_tools.ingest import ingest
    from aapd_tools.model.config import ModelConfig
    from aapd_tools.model.detect import run_detection
    from aapd_tools.sim.foreign import write_skid_steer
    from aapd_tools.tomlfile import tomllib
    from aapd_tools.workflows.detect import detect_files

    specs = channels_from_dict(tomllib.loads(MINIMAL))
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_skid_steer(Path(tmp) / "skid.mcap", n_robots=args.robots,
                               duration_s=args.duration)  # fmt: skip

        def rosbags() -> None:
            with AnyReader([bag]) as reader:
                for conn, _t, raw in reader.messages():
                    reader.deserialize(raw, conn.msgtype)

        ours = _cpu(lambda: ingest([bag], channels=specs), args.repeats)
        theirs = _cpu(rosbags, 1)
        table = ingest([bag], channels=specs).telemetry
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plain = _cpu(lambda: run_detection(table, ModelConfig(), None, ["motor"],
                                               candidates=False), args.repeats)  # fmt: skip
            cfg = ModelConfig(channels=specs)
            chan = _cpu(lambda: run_detection(table, cfg, None, ["motor", "wheel_effort"],
                                              candidates=False), args.repeats)  # fmt: skip
        chfile = Path(tmp) / "ch.toml"
        chfile.write_text(MINIMAL, encoding="utf-8")
        out = Path(tmp) / "d.parquet"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            det0 = _cpu(lambda: detect_files([bag], out, force=True), args.repeats)
            det1 = _cpu(lambda: detect_files([bag], out, force=True, channels=chfile),
                        args.repeats)  # fmt: skip
    print(f"ingest with channel {ours:.2f} s CPU, rosbags AnyReader+deserialize "
          f"{theirs:.2f} s: {theirs / ours:.1f}x (bar >= 5)")
    print(f"detect {det0:.2f} s CPU, with the channel file {det1:.2f} s: "
          f"{det1 / det0:.2f}x (bar <= 2)")
    print(f"model alone: motor {plain:.2f} s CPU, motor + wheel_effort {chan:.2f} s")


if __name__ == "__main__":
    main()
