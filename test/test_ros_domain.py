"""puma560_control.ros_domain: a free domain id, never 0, this environment's, or one in use."""

import random
import socket

import pytest

from puma560_control.ros_domain import DOMAIN_IDS, pick_domain


def test_avoids_this_environment_and_zero(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    domains = {pick_domain(random.Random(k)) for k in range(400)}
    assert 7 not in domains and 0 not in domains
    assert domains <= set(range(1, 102))  # above 101 the ports reach the ephemeral range
    assert len(domains) > 50  # really random over the free ones


def test_avoids_a_domain_whose_ports_are_bound(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '')
    busy = []
    for d in (3, 58):  # a bound socket anywhere in the block 7400 + 250 d ... + 249
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(('127.0.0.1', 7400 + 250 * d + 11))
        except OSError:
            s.close()
            pytest.skip(f'port of domain {d} already bound by another process')
        busy.append(s)
    try:
        domains = {pick_domain(random.Random(k)) for k in range(400)}
    finally:
        for s in busy:
            s.close()
    assert not domains & {3, 58}
    assert domains <= set(DOMAIN_IDS)
