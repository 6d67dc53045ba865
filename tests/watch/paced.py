"""A recorder made up for the tests: a finished MCAP copied message by message into a new
file at a multiple of its clock, as a recorder writes it (chunks flushed as they fill),
with irregular pauses, and a recorder that dies mid-chunk (no summary, no footer)."""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def paced_copy(
    src: Path, dst: Path, *, speed: float = 30.0, chunk_size: int = 32 * 1024,
    seed: int = 0, pauses: bool = True, die_after: float | None = None,
    on_flush: Callable[[float, int], None] | None = None,
) -> None:  # fmt: skip
    """Write ``src``'s messages into ``dst`` at ``speed`` × their clock.

    Args:
        die_after: stop after this share of the messages, leaving a torn chunk (the
            first bytes of a chunk record) and no footer; None: finish the file.
        on_flush: called with (wall time, the latest log time written) after each
            message (the writer flushes the file as it goes).
    """
    rng = np.random.default_rng(seed)
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        msgs = list(reader.iter_messages(log_time_order=True))
    t0 = msgs[0][2].log_time
    wall0 = time.monotonic()
    stop_at = None if die_after is None else int(len(msgs) * die_after)
    with dst.open("wb") as out:
        w = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="aapd-tools test recorder")
        sids = {sid: w.register_schema(s.name, s.encoding, s.data)
                for sid, s in summary.schemas.items()}  # fmt: skip
        for name, md in _metadata(src):
            w.add_metadata(name, md)
        cids = {cid: w.register_channel(c.topic, c.message_encoding, sids.get(c.schema_id, 0),
                                        c.metadata)
                for cid, c in summary.channels.items()}  # fmt: skip
        for i, (_, ch, m) in enumerate(msgs):
            if stop_at is not None and i >= stop_at:
                out.write(struct.pack("<BQ", 0x06, 1 << 20) + bytes(1000))  # a torn chunk
                out.flush()
                return
            due = wall0 + (m.log_time - t0) / 1e9 / speed
            if pauses and rng.random() < 0.002:
                due += float(rng.uniform(0.05, 0.4))  # an irregular pause
            lag = due - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            w.add_message(cids[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
            out.flush()
            if on_flush is not None:
                on_flush(time.monotonic(), m.log_time)
        w.finish()


def _metadata(src: Path) -> list[tuple[str, dict[str, str]]]:
    with src.open("rb") as f:
        return [(r.name, dict(r.metadata)) for r in make_reader(f).iter_metadata()]
