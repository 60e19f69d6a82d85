"""The servo's counters alone (puma560_control.servo.servo_stats.ServoStats). No ROS."""

import pytest

from puma560_control.servo.servo_stats import STAT_KEYS, ServoStats


def test_every_counter_starts_at_zero_and_no_other_key_exists():
    s = ServoStats()
    assert list(s) == list(STAT_KEYS) and not any(s.values())
    s['goals'] += 2
    assert s['goals'] == 2
    with pytest.raises(KeyError, match="'gaols' is not a servo counter"):
        s['gaols'] = 1
    with pytest.raises(KeyError):
        s['gaols'] += 1


def test_a_period_counts_itself_and_its_saturation():
    s = ServoStats()
    for status in (0, 1, 1, 0):
        s.period(status)
    assert (s['periods'], s['saturated']) == (4, 2)


def test_the_status_line_reports_the_counters():
    s = ServoStats()
    s.period(1)
    s['rejected_goals'] = 3
    s['poses'] = 7
    line = s.status_line()
    assert line.startswith('periods 1, saturated 1,')
    assert '(+3 rejected)' in line and 'target poses 7' in line
