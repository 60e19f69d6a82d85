"""
:class:`Recorder`: records topics into an MCAP file (the package docstring says how); the
composition of its subscriptions (:mod:`.subscriptions`), its file (:mod:`.mcap_sink`) and,
on a node of its own, the thread that spins it.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterable

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from puma560_control.tools.record.mcap_sink import McapSink
from puma560_control.tools.record.qos import DEPTH
from puma560_control.tools.record.stats import TopicStats, format_summary
from puma560_control.tools.record.subscriptions import Subscriptions, Topic
from puma560_control.tools.record.topics import DEFAULT_TOPICS

__all__ = ['Recorder']

_BATCH_S = 0.005  # [s] an own SingleThreadedExecutor's pause between spins: batches


class Recorder:
    """
    Records ``topics`` into the MCAP file ``path`` (package docstring).

    Give either ``node`` (the recorder adds its subscriptions and discovery timer to it; the
    caller spins it) or ``context`` (default: rclpy's global one, initialised by the
    caller): then the recorder has its own node ``node_name`` and spins it in its own
    thread between :meth:`start` and :meth:`stop`. compression: 'zstd', 'lz4' or 'none';
    depth: the subscriptions' queue depth; discovery_period_s [s]: how often the graph is
    looked at; message_info: pass rmw's message info to the callbacks (sequence numbers,
    source timestamps); default True with an own node, False on a caller's node;
    executor: the own node's, 'single' (SingleThreadedExecutor: message info, spun in
    5 ms batches) or 'events' (EventsExecutor, no message info); types: {topic: type} of
    topics to subscribe at once (package docstring).

    :meth:`stop` (also on ``with`` exit) unsubscribes, writes what was queued, closes the
    file and returns the per-topic :class:`TopicStats`; it is safe to call twice. Bad
    arguments raise ValueError.
    """

    def __init__(self, path: str | os.PathLike, topics: Iterable[str] = DEFAULT_TOPICS, *,
                 node: Node | None = None, context: Context | None = None,
                 node_name: str = 'recorder', compression: str = 'zstd', depth: int = DEPTH,
                 discovery_period_s: float = 0.1, message_info: bool | None = None,
                 executor: str = 'single', types: dict[str, str] | None = None):  # fmt: skip
        if node is not None and context is not None:
            raise ValueError('give a node or a context, not both')
        self.errors: list[str] = []
        self._sink = McapSink(path, compression, self.errors)  # checks compression
        if not isinstance(depth, int) or depth < 1:
            raise ValueError(f'depth must be an int >= 1, got {depth!r}')
        if executor not in ('single', 'events'):
            raise ValueError(f"executor must be 'single' or 'events', got {executor!r}")
        if executor == 'events' and message_info:
            raise ValueError("executor='events' cannot pass message info to callbacks")
        if not discovery_period_s > 0:
            raise ValueError(f'discovery_period_s must be > 0, got {discovery_period_s!r}')
        names = [topics] if isinstance(topics, str) else list(topics)
        if not names or not all(isinstance(t, str) and t for t in names):
            raise ValueError(f'topics needs at least one non-empty name, got {topics!r}')
        self.path = self._sink.path
        self._own = node is None
        self.node = node if node is not None else Node(node_name, context=context)
        self._executor = None
        try:
            wanted: dict[str, Topic] = {}
            for t in names:
                full = self.node.resolve_topic_name(t)
                wanted.setdefault(full, Topic(full))
            declared: dict[str, str] = {}
            for t, type_name in (types or {}).items():
                full = self.node.resolve_topic_name(t)
                if full not in wanted:
                    raise ValueError(f'types: {t} is not one of the recorded topics')
                declared[full] = type_name
        except Exception:
            if self._own:
                self.node.destroy_node()
            raise
        self._period = float(discovery_period_s)
        self._executor_kind = executor
        own_single = self._own and executor == 'single'
        self._info = own_single if message_info is None else bool(message_info)
        self._subs = Subscriptions(self.node, wanted, declared, self._sink, depth, self._info,
                                   drain=own_single)  # fmt: skip
        self._timer = None
        self._spin: threading.Thread | None = None
        self._spin_stop = threading.Event()
        self._started = self._stopped = False
        self._start_ns = self._stop_ns = 0

    # -- life cycle ------------------------------------------------------------------
    def start(self) -> None:
        """Open the file and begin recording (subscribes to the topics already there)."""
        if self._started or self._stopped:
            raise RuntimeError('Recorder.start() was called already (or after close())')
        self._sink.open()
        self._started = True
        self._start_ns = time.time_ns()
        self._subs.discover()
        self._timer = self.node.create_timer(self._period, self._subs.discover)
        if self._own:
            kind = SingleThreadedExecutor if self._executor_kind == 'single' else EventsExecutor
            self._executor = kind(context=self.node.context)
            self._executor.add_node(self.node)
            self._spin = threading.Thread(target=self._spin_loop, name='recorder-spin',
                                          daemon=True)  # fmt: skip
            self._spin.start()

    def stop(self) -> list[TopicStats]:
        """Stop, write what was received, close the file; the per-topic stats."""
        if not self._started or self._stopped:
            return self.stats()
        self._stopped = self._subs.stopped = True
        self._stop_ns = time.time_ns()
        try:
            self._spin_stop.set()
            if self._spin is not None:
                self._spin.join()
            if self._timer is not None:
                self.node.destroy_timer(self._timer)
            self._subs.destroy()
            if self._executor is not None:
                self._executor.shutdown()
        finally:
            try:
                self._sink.close()
            finally:
                if self._own:
                    self.node.destroy_node()
        return self.stats()

    def close(self) -> None:
        """:meth:`stop`, or just release the node if the recorder never started."""
        if self._started:
            self.stop()
        elif self._own and not self._stopped:
            self._stopped = self._subs.stopped = True
            self.node.destroy_node()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- state -----------------------------------------------------------------------
    def stats(self) -> list[TopicStats]:
        """A snapshot of the per-topic counts, in the order the topics were given."""
        out = []
        for t in self._subs.topics.values():
            s = TopicStats(**vars(t.stats))
            if self._info and t.reliable and t.tracker.counting and t.channel:
                s.lost = t.tracker.lost
            out.append(s)
        return out

    @property
    def duration_s(self) -> float:
        """Wall time from start to stop (or now) [s]."""
        end = self._stop_ns if self._stopped else time.time_ns()
        return (end - self._start_ns) * 1e-9 if self._started else 0.0

    @property
    def queue_high_water(self) -> int:
        """The most messages that waited for the file at once so far (:class:`McapSink`)."""
        return self._sink.high_water

    def summary(self) -> str:
        return format_summary(self.path, self.stats(), self.duration_s, self.queue_high_water)

    def is_recording(self, topics: Iterable[str] | None = None) -> bool:
        """True once each of ``topics`` (default: all given) is subscribed and matched
        with at least one publisher."""
        wanted = self._subs.topics
        names = wanted if topics is None else [self.node.resolve_topic_name(t)
                                               for t in topics]  # fmt: skip
        for name in names:
            t = wanted.get(name)
            if t is None:
                raise ValueError(f'{name} is not one of the recorded topics')
            sub = t.sub
            if sub is None or sub.get_publisher_count() < 1:
                return False
        return True

    def wait_until_recording(self, topics: Iterable[str] | None = None,
                             timeout: float = 10.0) -> None:  # fmt: skip
        """Block until :meth:`is_recording` (own-thread recorders only); TimeoutError."""
        if not self._own:
            raise RuntimeError("a recorder on a caller's node is spun by the caller: poll "
                               'is_recording() while spinning instead')  # fmt: skip
        deadline = time.monotonic() + timeout
        while not self.is_recording(topics):
            self.raise_errors()
            if time.monotonic() > deadline:
                missing = [s.topic for s in self.stats() if not s.type]
                raise TimeoutError(f'not recording within {timeout} s; not subscribed: '
                                   f'{missing}')  # fmt: skip
            time.sleep(0.01)

    def raise_errors(self) -> None:
        """RuntimeError with the recorder's errors (spinning, writing), if any."""
        if self.errors:
            raise RuntimeError('recorder failed: ' + '; '.join(self.errors))

    def _spin_loop(self) -> None:
        try:
            pause = _BATCH_S if self._executor_kind == 'single' else 0.0
            while not self._spin_stop.is_set():
                self._executor.spin_once(timeout_sec=0.05)
                if pause:
                    time.sleep(pause)
        except Exception as exc:  # report it; stop() still closes the file
            self.errors.append(f'spinning: {type(exc).__name__}: {exc}')
