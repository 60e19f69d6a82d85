"""
The counts of a recording: per topic received, written and lost (:class:`TopicStats`,
:class:`SequenceTracker`), and the table printed at its end (:func:`format_summary`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ['SequenceTracker', 'TopicStats', 'format_summary']


class SequenceTracker:
    """
    Messages missing from a publisher's sequence numbers (1, 2, 3, ... per publisher). Only
    meaningful for one reliable publisher (``counting``): with several, their numbers
    interleave. A number at or below the last one (another or a restarted publisher)
    starts a new run instead of counting as lost.
    """

    def __init__(self):
        self.last: int | None = None
        self.lost = 0
        self.restarts = 0
        self.counting = True

    def feed(self, seq: int) -> None:
        if self.last is not None:
            if seq > self.last + 1:
                if self.counting:
                    self.lost += seq - self.last - 1
            elif seq <= self.last:
                self.restarts += 1
        self.last = seq



@dataclass
class TopicStats:
    """
    One topic of a recording so far. type: '' until subscribed; received: messages the
    callbacks got; written: messages in the file; lost: gaps in the publisher's sequence
    numbers (None when not countable: no sequence numbers, several or best-effort
    publishers); first_ns, last_ns: log times [ns] of the first and last written message;
    note: why the topic is not recorded, if so.
    """

    topic: str
    type: str = ''
    received: int = 0
    written: int = 0
    lost: int | None = None
    first_ns: int = 0
    last_ns: int = 0
    note: str = ''

    @property
    def rate_hz(self) -> float | None:
        """Mean message rate over the topic's first to last message [Hz]."""
        if self.written < 2 or self.last_ns <= self.first_ns:
            return None
        return (self.written - 1) / ((self.last_ns - self.first_ns) * 1e-9)


def format_summary(path, stats: Sequence[TopicStats], duration_s: float,
                   queue_high_water: int | None = None) -> str:  # fmt: skip
    """The end-of-recording table: topic, type, count, rate, lost; then, if given, the
    writer queue's high-water mark [messages]."""
    total = sum(s.written for s in stats)
    width = max([len(s.topic) for s in stats] + [5])
    twidth = max([len(s.type or '-') for s in stats] + [4])
    lines = [f'recorded {path}: {total} messages in {duration_s:.2f} s',
             f'{"topic":<{width}}  {"type":<{twidth}}  {"count":>7}  {"rate [Hz]":>9}  lost']
    for s in stats:
        rate = f'{s.rate_hz:9.1f}' if s.rate_hz is not None else f'{"-":>9}'
        lost = '-' if s.lost is None else str(s.lost)
        extra = f'  ({s.note})' if s.note else ''
        if s.received != s.written:
            extra += f'  ({s.received - s.written} received but not written)'
        lines.append(f'{s.topic:<{width}}  {s.type or "-":<{twidth}}  {s.written:>7}  {rate}  '
                     f'{lost}{extra}')  # fmt: skip
    if queue_high_water is not None:
        lines.append(f'writer queue: at most {queue_high_water} messages waiting')
    return '\n'.join(lines)
