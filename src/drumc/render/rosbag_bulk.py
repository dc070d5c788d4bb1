"""Blocks of fixed-size messages into rosbags' MCAP writer, one numpy array per block.

rosbags writes one message with a dozen Python calls (a record built in a
BytesIO, an index entry, the bag's counters), and a bag of one JointState
per sample is 135,486 messages for Alive: 0.8 s of a cold build.  Every
message of the bag has the same size, so a block of them is laid out as one
``(m, 31 + w)`` byte array instead, and the chunk's message index as one
``(n, 2)`` uint64 array, byte for byte what ``McapWriter.write`` and
``McapWriter.close_chunk`` of rosbags 0.11 write (``tests/test_ros.py``
compares the two writers' files).

Only the messages go this way: the bag is opened, its connection added and
its summary, statistics and metadata written by rosbags itself.  A rosbags
whose MCAP writer is laid out otherwise gets the messages one at a time
through its public ``Writer.write``: the same file, only slower.
"""

from __future__ import annotations

from collections import defaultdict
from io import BytesIO

import numpy as np

CHUNK_BYTES = 2**20  # rosbags closes a chunk as soon as it holds more than this
MESSAGE_OP, CHUNK_OP, INDEX_OP = 0x05, 0x06, 0x07
RECORD_HEAD = 31  # opcode 1, length 8, channel 2, sequence 4, log time 8, publish time 8
NO_CHUNK = (2**63 - 1, 0)  # a new chunk's (start, end) times, as rosbags sets them


def _mcap():
    """rosbags' MCAP writer module if it is the layout this module writes into, else None."""
    from rosbags.rosbag2 import storage_mcap

    needed = ("McapWriter", "PendingChunk", "write_record", "write_string", "write_uint64")
    return storage_mcap if all(hasattr(storage_mcap, name) for name in needed) else None


class BulkMessages:
    """Writes blocks of messages of one connection of an open rosbags ``Writer``."""

    def __init__(self, bag, connection) -> None:
        self.bag, self.connection = bag, connection
        self.mcap = _mcap()
        self.bulk = self.mcap is not None and type(bag.storage) is self.mcap.McapWriter
        self.stamps: list[np.ndarray] = []  # the open chunk's message times and offsets
        self.offsets: list[np.ndarray] = []

    def write(self, stamps: np.ndarray, messages: np.ndarray) -> None:
        """Messages (m, w) uint8 at bag times ``stamps`` (m,) ns, increasing."""
        if not self.bulk:
            for stamp, message in zip(stamps.tolist(), messages, strict=True):
                self.bag.write(self.connection, stamp, message.tobytes())
            return
        records = self._records(stamps, messages)
        size = records.shape[1]
        start = 0
        while start < len(records):
            at = self.bag.storage.chunk.bio.tell()
            room = (CHUNK_BYTES - at) // size + 1  # the message that crosses the limit closes it
            stop = min(len(records), start + room)
            self._append(stamps[start:stop], records[start:stop], at)
            if stop - start == room:
                self._close_chunk()
            start = stop

    def close(self) -> None:
        """Close the open chunk if it holds messages (before the bag's own ``close``)."""
        if self.bulk and self.stamps:
            self._close_chunk()

    def _records(self, stamps: np.ndarray, messages: np.ndarray) -> np.ndarray:
        m, width = messages.shape
        records = np.empty((m, RECORD_HEAD + width), dtype=np.uint8)
        records[:, 0] = MESSAGE_OP
        records[:, 1:9] = np.array([RECORD_HEAD - 9 + width], "<u8").view(np.uint8)
        records[:, 9:11] = np.array([self.connection.id], "<u2").view(np.uint8)
        records[:, 11:15] = 0  # sequence
        times = np.ascontiguousarray(stamps, dtype="<u8").view(np.uint8).reshape(m, 8)
        records[:, 15:23] = times  # log time
        records[:, 23:31] = times  # publish time
        records[:, 31:] = messages
        return records

    def _append(self, stamps: np.ndarray, records: np.ndarray, at: int) -> None:
        """What rosbags' ``Writer.write`` and ``McapWriter.write`` record, for a run of messages."""
        bag, storage, cid = self.bag, self.bag.storage, self.connection.id
        chunk = storage.chunk
        first, last, count = int(stamps.min()), int(stamps.max()), len(stamps)
        chunk.bio.write(records.tobytes())
        chunk.message_start_time = min(first, chunk.message_start_time)
        chunk.message_end_time = max(last, chunk.message_end_time)
        storage.message_start_time = min(first, storage.message_start_time)
        storage.message_end_time = max(last, storage.message_end_time)
        storage.channel_stats[cid] += count
        bag.counts[cid] += count
        bag.min_timestamp = min(first, bag.min_timestamp)
        bag.max_timestamp = max(last, bag.max_timestamp)
        self.stamps.append(np.asarray(stamps, dtype=np.int64))
        self.offsets.append(at + records.shape[1] * np.arange(count, dtype=np.int64))

    def _close_chunk(self) -> None:
        """rosbags' ``close_chunk`` for a chunk of this connection's messages only."""
        mcap, storage = self.mcap, self.bag.storage
        chunk, out = storage.chunk, storage.bio
        assert mcap is not None and not chunk.msgs  # no message came in through rosbags
        body = chunk.bio.getvalue()
        compressed = storage.compressor(body)
        rec = BytesIO()
        for value in (chunk.message_start_time, chunk.message_end_time, len(body)):
            mcap.write_uint64(rec, value)
        rec.write(b"\0\0\0\0")  # no CRC, as rosbags writes it
        mcap.write_string(rec, storage.compression)
        mcap.write_uint64(rec, len(compressed))
        rec.write(compressed)
        chunk_start = out.tell()
        mcap.write_record(out, CHUNK_OP, rec)
        chunk_end = out.tell()
        index_at = out.tell()
        pairs = np.column_stack([np.concatenate(self.stamps), np.concatenate(self.offsets)])
        rec = BytesIO()
        rec.write(self.connection.id.to_bytes(2, "little"))
        rec.write((16 * len(pairs)).to_bytes(4, "little"))
        rec.write(pairs.astype("<u8").tobytes())
        mcap.write_record(out, INDEX_OP, rec)
        rec = BytesIO()
        for value in (chunk.message_start_time, chunk.message_end_time, chunk_start):
            mcap.write_uint64(rec, value)
        mcap.write_uint64(rec, chunk_end - chunk_start)
        rec.write((10).to_bytes(4, "little"))  # one (channel, offset) pair
        rec.write(self.connection.id.to_bytes(2, "little"))
        mcap.write_uint64(rec, index_at)
        mcap.write_uint64(rec, out.tell() - chunk_end)
        mcap.write_string(rec, storage.compression)
        mcap.write_uint64(rec, len(compressed))
        mcap.write_uint64(rec, len(body))
        storage.chunks.append(rec)
        storage.chunk = mcap.PendingChunk(*NO_CHUNK, BytesIO(), defaultdict(list))
        self.stamps, self.offsets = [], []
