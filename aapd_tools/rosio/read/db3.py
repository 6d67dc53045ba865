"""rosbag2 SQLite storage (``.db3``), read with the standard library's ``sqlite3``.

The ``topics`` table gives the channels, ``message_definitions`` (when present, rosbag2
Iron and later) their schemas, and the ``messages`` table the raw messages, read in row
(``id``) order in blocks of `BATCH` rows. Rows with a non-integer topic id or time, or a
non-blob payload, are skipped; ``expected`` is the row count.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from aapd_tools.errors import IngestError
from aapd_tools.rosio.read.raw import BATCH, Batch, Connection, normalize_type, pack

__all__ = ["Db3Source"]


class Db3Source:
    """A rosbag2 SQLite storage file, read with the standard library."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.channels: dict[int, Connection] = {}
        self.warnings: list[str] = []
        self.expected: int | None = None
        self.metadata: dict[str, dict[str, str]] = {}

    def batches(self) -> Iterator[Batch]:
        try:
            con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
        except sqlite3.Error as err:
            msg = f"{self.path}: cannot open as SQLite ({err})"
            raise IngestError(msg) from err
        try:
            yield from self._read(con)
        except sqlite3.DatabaseError as err:
            msg = f"{self.path}: not a readable rosbag2 SQLite file ({err})"
            raise IngestError(msg) from err
        finally:
            con.close()

    def _read(self, con: sqlite3.Connection) -> Iterator[Batch]:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"topics", "messages"} <= tables:
            msg = f"{self.path}: SQLite file without rosbag2 'topics' and 'messages' tables"
            raise IngestError(msg)
        defs: dict[str, tuple[str, str]] = {}
        if "message_definitions" in tables:
            for typ, enc, text in con.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                defs[normalize_type(str(typ or ""))] = (str(enc or ""), str(text or ""))
        for tid, name, typ, fmt in con.execute(
            "SELECT id, name, type, serialization_format FROM topics"
        ):
            mtype = normalize_type(str(typ or ""))
            enc, text = defs.get(mtype, ("", ""))
            self.channels[int(tid or 0)] = Connection(
                str(name or ""), mtype, str(fmt or ""), enc, text
            )
        self.expected = int(con.execute("SELECT count(*) FROM messages").fetchone()[0])
        cur = con.execute(
            "SELECT topic_id, timestamp, data FROM messages WHERE typeof(topic_id) = 'integer'"
            " AND typeof(timestamp) = 'integer' AND typeof(data) = 'blob' ORDER BY id"
        )
        while rows := cur.fetchmany(BATCH):
            cids = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
            times = np.fromiter((r[1] for r in rows), dtype=np.int64, count=len(rows))
            buf, starts, lengths = pack([r[2] for r in rows])
            yield Batch(cids, times, buf, starts, lengths)
