"""
The MCAP file of a recording (:class:`McapSink`): the ROS 2 profile as rosbag2's MCAP
storage writes it, schemas and channels registered as topics are subscribed, and a writer
thread that takes the queued messages off the subscription path.

The chunk indexes (:class:`ChunkIndexSpool`): mcap's Writer keeps a ChunkIndex object per
chunk written until ``finish()`` puts them in the summary section, 925 B of Python heap
each (a dataclass and a dict of the chunk's message-index offsets; tracemalloc, the demo's
topic mix) and 1.7 kB of RSS; the 1 kHz streams fill a 1 MB chunk about every second, so
the recorder grew 5.2 MB/h (a synthetic load of the soak's topics, docs/OPERATIONS.md).
Here each index is serialized as its chunk is done, by mcap's own ``ChunkIndex.write``
(the bytes the summary gets), into an unnamed file beside the recording (not /tmp, which
may be memory), ~150 B each, and copied into the summary at the end: the recorder's
memory does not grow with the chunks, and the file is the same byte for byte.
"""

from __future__ import annotations

import os
import queue
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, Writer

from puma560_control.tools.recording import MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING

__all__ = ['McapSink', 'COMPRESSION', 'CHUNK_SIZE', 'ChunkIndexSpool', 'spool_chunk_indexes']

CHUNK_SIZE = 1024 * 1024  # [bytes] per MCAP chunk
ROS_DISTRO = 'jazzy'  # of the ros-jazzy-* wheels, when ROS_DISTRO is not set
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}  # fmt: skip
_LIBRARY = 'puma560_control.record'
# the Writer's list of ChunkIndex objects (mcap 1.6.0, requirements.txt): appended to once
# per chunk, iterated once by finish(), which calls each item's write(summary builder)
_CHUNK_INDICES = '_Writer__chunk_indices'


class _Records:
    """Serialized records that finish() writes as if they were one index record."""

    def __init__(self, data: bytes):
        self._data = data

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self._data)


class ChunkIndexSpool:
    """
    The chunk indexes of one Writer in an unnamed file in ``directory`` (module docstring):
    :meth:`append` serializes one, iterating yields them all as one record for finish();
    ``count``: indexes appended; :meth:`close` releases the file (the system deletes it).
    """

    def __init__(self, directory: str | os.PathLike):
        self._file = tempfile.TemporaryFile(dir=directory)  # noqa: SIM115 (close())
        self._builder = RecordBuilder()
        self.count = 0

    def append(self, index: ChunkIndex) -> None:
        index.write(self._builder)
        self._file.write(self._builder.end())
        self.count += 1

    def __iter__(self) -> Iterator[_Records]:
        self._file.seek(0)
        data = self._file.read()
        self._file.seek(0, os.SEEK_END)
        yield _Records(data)

    def close(self) -> None:
        self._file.close()


def spool_chunk_indexes(writer: Writer, directory: str | os.PathLike) -> ChunkIndexSpool | None:
    """Give ``writer`` (before its first chunk) a :class:`ChunkIndexSpool` in ``directory``
    for its chunk indexes; None, and the Writer's own list kept, if this mcap does not keep
    them where 1.6.0 does (the file is the same either way; only the memory differs)."""
    if getattr(writer, _CHUNK_INDICES, None) != []:
        return None
    spool = ChunkIndexSpool(directory)
    setattr(writer, _CHUNK_INDICES, spool)
    return spool


class McapSink:
    """
    Writes the MCAP file ``path``. :meth:`open` creates it and starts the writer thread;
    :meth:`channel` registers a topic (its schema once per type); ``put((topic, log_ns,
    pub_ns, seq, data))`` queues one message of a ``topic`` that has ``channel`` (from
    :meth:`channel`) and ``stats`` (:class:`stats.TopicStats`: written, first_ns and
    last_ns are counted here, as the file gets them); :meth:`close` writes what is queued
    and closes the file. Errors go to the list ``errors``. ``high_water``: the most
    messages that were waiting when the writer thread took one (the queue has no bound,
    so that nothing is dropped: this says how far the writer fell behind); ``queued``:
    how many wait now.
    """

    def __init__(self, path: str | os.PathLike, compression: str, errors: list[str]):
        if compression not in COMPRESSION:
            raise ValueError(f'compression must be one of {sorted(COMPRESSION)}, '
                             f'got {compression!r}')  # fmt: skip
        self.path = Path(path)
        self.errors = errors
        self._compression = COMPRESSION[compression]
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self.put = self._queue.put
        self.high_water = 0
        self._lock = threading.Lock()  # the Writer: discovery and writer threads
        self._writer: Writer | None = None
        self._file = None
        self.spool: ChunkIndexSpool | None = None
        self._schemas: dict[str, int] = {}
        self._thread: threading.Thread | None = None

    def open(self) -> None:
        """Create the file (ValueError naming it if it cannot be written), start writing."""
        try:
            self._file = open(self.path, 'wb')  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise ValueError(f'cannot write {self.path}: {exc.strerror or exc}') from exc
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=self._compression)
        try:
            self.spool = spool_chunk_indexes(self._writer, self.path.parent)
        except OSError as exc:
            self._file.close()
            raise ValueError(f'cannot write beside {self.path}: {exc.strerror or exc}') from exc
        self._writer.start(profile=PROFILE, library=_LIBRARY)
        self._writer.add_metadata('rosbag2',
                                  {'ROS_DISTRO': os.environ.get('ROS_DISTRO', ROS_DISTRO)})
        self._thread = threading.Thread(target=self._write_loop, name='recorder-writer',
                                        daemon=True)  # fmt: skip
        self._thread.start()

    def channel(self, topic: str, type_name: str, definition: str,
                metadata: dict[str, str]) -> int:  # fmt: skip
        """Register ``topic`` of ``type_name`` (its ros2msg ``definition``); its channel id."""
        with self._lock:
            schema = self._schemas.get(type_name)
            if schema is None:
                schema = self._writer.register_schema(type_name, SCHEMA_ENCODING,
                                                      definition.encode())  # fmt: skip
                self._schemas[type_name] = schema
            return self._writer.register_channel(topic, MESSAGE_ENCODING, schema, metadata)

    @property
    def queued(self) -> int:
        """Messages waiting for the writer thread now."""
        return self._queue.qsize()

    def close(self) -> None:
        """Write what was queued, finish and close the file (after :meth:`open` only)."""
        self._queue.put(None)
        self._thread.join()
        try:
            with self._lock:
                self._writer.finish()
        except Exception as exc:
            self.errors.append(f'closing {self.path}: {exc}')
        finally:
            self._file.close()
            if self.spool is not None:
                self.spool.close()

    def _write_loop(self) -> None:
        """Write queued messages until the sentinel; on a write error keep draining (the
        count of written messages then says what is missing)."""
        get, waiting = self._queue.get, self._queue.qsize
        while True:
            item = get()
            if item is None:
                return
            depth = waiting() + 1  # this one and those behind it
            if depth > self.high_water:
                self.high_water = depth
            topic, log_ns, pub_ns, seq, data = item
            try:
                with self._lock:
                    self._writer.add_message(topic.channel, log_ns, data, pub_ns,
                                             seq & 0xFFFFFFFF)  # fmt: skip
            except Exception as exc:
                if len(self.errors) < 10:
                    self.errors.append(f'writing {topic.stats.topic}: {exc}')
                continue
            s = topic.stats
            if s.written == 0:
                s.first_ns = log_ns
            s.written += 1
            s.last_ns = max(s.last_ns, log_ns)
