"""
The servo's loop statistics on /diagnostics (issue 20 Part B item 6): ``exec_*`` covers a
period's whole work (the observation included), ``command_*`` the part up to the command's
publication. Checked structurally in lockstep (three nodes, simulated time): each period's
time to the command is part of its execution time, so its mean and max cannot exceed
the execution time's. No timing threshold: timings belong in bench/bench_servo_period.py.
"""

import time

from puma560_control.composition.harness import LockstepLoop


def test_execution_time_includes_the_observation_and_the_command_time_is_reported():
    with LockstepLoop() as loop:
        loop.run_until(0.3)
        s = loop.servo.loop.summary(time.perf_counter())
    assert s['periods'] > 0
    # the observation work after the command (error sums, the observation topics' checks)
    # takes microseconds every period: the mean execution time is strictly the larger
    assert 0.0 < s['command_mean_s'] < s['exec_mean_s']
    assert s['command_max_s'] <= s['exec_max_s']
