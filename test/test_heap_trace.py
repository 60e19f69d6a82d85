"""The opt-in heap snapshots (puma560_control.nodes.heap_trace), ROS-free."""

from __future__ import annotations

import tracemalloc

import pytest

from puma560_control.nodes.heap_trace import (
    ENV_DIR,
    ENV_FRAMES,
    ENV_PERIOD,
    HeapSnapshots,
    top_growth,
)


@pytest.fixture
def not_tracing():
    assert not tracemalloc.is_tracing()
    yield
    if tracemalloc.is_tracing():
        tracemalloc.stop()


def test_unset_or_empty_means_nothing(not_tracing):
    assert HeapSnapshots.from_env('p', {}) is None
    assert HeapSnapshots.from_env('p', {ENV_DIR: ''}) is None
    assert not tracemalloc.is_tracing()


@pytest.mark.parametrize('name, value', [(ENV_PERIOD, '0'), (ENV_PERIOD, 'soon'),
                                         (ENV_PERIOD, 'inf'), (ENV_FRAMES, '0'),
                                         (ENV_FRAMES, '2.5')])  # fmt: skip
def test_bad_values_name_the_variable(tmp_path, not_tracing, name, value):
    with pytest.raises(ValueError, match=name):
        HeapSnapshots.from_env('p', {ENV_DIR: str(tmp_path), name: value})
    assert not tracemalloc.is_tracing()


def test_periodic_snapshots_and_the_growth_between_them(tmp_path, not_tracing):
    now = [100.0]
    heap = HeapSnapshots(tmp_path / 'snaps', 'ArmSim+ServoNode', period_s=30.0,
                         clock=lambda: now[0])  # fmt: skip
    assert tracemalloc.is_tracing()
    now[0] = 129.9
    assert heap.poll() is None
    now[0] = 130.0
    first = heap.poll()
    assert first is not None and first.name.startswith('ArmSim+ServoNode-')
    kept = [bytearray(4096) for _ in range(256)]  # 1 MiB that stays
    now[0] = 150.0
    assert heap.poll() is None  # 20 s after the last one
    now[0] = 160.0
    second = heap.poll()
    heap.close()
    assert not tracemalloc.is_tracing()
    assert sorted(p.name for p in (tmp_path / 'snaps').iterdir()) == \
        [first.name, second.name, f'{heap.prefix}-002.tm']  # fmt: skip
    lines = top_growth(first, second, top=3, key='lineno')
    size_kb = float(lines[1].split()[0])
    assert 'test_heap_trace.py' in lines[1] and 1024 <= size_kb < 1100, lines
    assert len(kept) == 256


def test_tracing_started_elsewhere_is_left_on(tmp_path, not_tracing):
    tracemalloc.start()
    HeapSnapshots(tmp_path, 'p').close()
    assert tracemalloc.is_tracing()
