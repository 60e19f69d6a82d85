"""
No silent skips in CI: with CI=true (``.ci/run`` sets it) a skipped test or test module
fails instead, unless it is in :data:`ALLOWED_SKIPS` with the reason it may skip there.

A skip outside CI (a developer's machine without a browser, say) stays a skip. Loaded by
test/conftest.py; a pytest plugin (``-p skip_policy``) for the test of this module.
"""

import os

import pytest

# nodeid -> why the skip is not a hidden failure. Keep it short: every entry is a test CI
# may not run.
ALLOWED_SKIPS = {
    'test/test_ros_domain.py::test_avoids_a_domain_whose_ports_are_bound':
        'needs two UDP ports free; another process on a shared machine may hold one, which '
        'says nothing about the code',
    'test/test_plan_worker.py::test_the_process_leaves_the_cpu_its_parent_is_pinned_to':
        'skips only on a machine with a single CPU, where there is no other CPU to move the '
        'planning process to',
}


def in_ci() -> bool:
    return os.environ.get('CI', '').lower() in ('1', 'true', 'yes')


def _failed(report, what: str) -> None:
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = 'failed'
    report.longrepr = (f'{what} skipped in CI ({reason}); a test CI must run may not skip: '
                       'fix the environment or add it to test/skip_policy.ALLOWED_SKIPS '
                       'with the reason')  # fmt: skip


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if (in_ci() and report.skipped and not hasattr(report, 'wasxfail')
            and item.nodeid not in ALLOWED_SKIPS):  # fmt: skip
        _failed(report, item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if in_ci() and report.skipped and collector.nodeid not in ALLOWED_SKIPS:
        _failed(report, collector.nodeid or 'a module')
