"""
The servo's counters (:class:`ServoStats`): what the core counts as it runs, read by the
node's status line and /diagnostics, the lockstep harness and the tests. No ROS.
"""

from __future__ import annotations

__all__ = ['ServoStats', 'STAT_KEYS']

# every counter, each an int from 0; a key not here is an error, not a new counter
STAT_KEYS = (
    'periods',  # periods computed (a command sent)
    'saturated',  # of them, with some joint saturated at the D/A
    'local_evaluations',  # periods on the local model's A, B, C, g (stale terms, local_model)
    'goals',  # goals accepted (joint goals and target poses)
    'rejected_goals',  # goals refused (joint goals and target poses)
    'rejected_terms',  # dynamics_terms refused
    'rejected_states',  # joint_states refused
    'stale_events',  # stale dynamics_terms episodes
    'stretched_goals',  # joint goals slowed down to the limits
    'state_lost_events',  # joint_states lost (state_timeout_s)
    'hold_commands',  # gravity-hold commands sent while states were lost
    'aborted_goals',  # goals dropped when states returned
    'nonfinite_torques',  # periods whose torque was not finite (a fallback sent instead)
    'stops_beyond_limits',  # restarts whose stop could not end inside the position limits
    'poses',  # target poses accepted
    'rejected_poses',  # target poses refused
    'cartesian_periods',  # periods with a Cartesian reference
    'rejected_task_terms',  # task_terms refused
    'task_stale_events',  # stale task_terms episodes
    'task_local_evaluations',  # Cartesian periods on locally evaluated task terms
    'ik_failures',  # IK-baseline periods whose reference sample had no IK solution
    'holds',  # ~/hold requests carried out
    'dropped_plans',  # plans made off the loop dropped: their reference was replaced first,
    # or a hold (or an outage) came while they were pending
)


class ServoStats(dict):
    """The counters of :data:`STAT_KEYS`, all 0 at the start: a dict (``stats['periods']``)
    whose keys are fixed (an unknown key raises KeyError, also on assignment)."""

    def __init__(self):
        super().__init__(dict.fromkeys(STAT_KEYS, 0))

    def __setitem__(self, key, value) -> None:
        if key not in self:
            raise KeyError(f'{key!r} is not a servo counter (STAT_KEYS)')
        super().__setitem__(key, value)

    def period(self, status: int) -> None:
        """One period done: ``status`` 1 if the D/A saturated, else 0."""
        super().__setitem__('periods', self['periods'] + 1)
        super().__setitem__('saturated', self['saturated'] + status)

    def status_line(self) -> str:
        """The node's periodic status line."""
        s = self
        return (f'periods {s["periods"]}, saturated {s["saturated"]}, local evaluations '
                f'{s["local_evaluations"]}, goals {s["goals"]} (+{s["rejected_goals"]} '
                f'rejected), rejected joint_states {s["rejected_states"]}, dynamics_terms '
                f'{s["rejected_terms"]}, task_terms {s["rejected_task_terms"]}; target poses '
                f'{s["poses"]} (+{s["rejected_poses"]} rejected), Cartesian periods '
                f'{s["cartesian_periods"]}')  # fmt: skip
