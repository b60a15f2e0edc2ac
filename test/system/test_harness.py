"""The system tests' harness: what keeps two test sessions at once (CI's) apart."""

from __future__ import annotations

import pytest

from .harness import _domain_range, udp_port_range


def test_sessions_with_disjoint_domains_get_disjoint_udp_ports(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The domain ranges .ci/run hands out to three sessions give three disjoint port ranges,
    all inside 2000-7399 (below DDS's ports and the kernel's ephemeral ones)."""
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    seen: set[int] = set()
    for domains in ("1-30", "34-63", "67-96", "0-101"):
        monkeypatch.setenv("DEA_TEST_DOMAINS", domains)
        ports = udp_port_range()
        assert ports.start >= 2000
        assert ports.stop <= 7400
        if domains != "0-101":
            assert seen.isdisjoint(ports), domains
            seen.update(ports)


def test_the_workers_of_one_session_get_disjoint_domains_within_its_range(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """pytest-xdist's workers each take a slice of the session's domains: no two share one."""
    monkeypatch.setenv("DEA_TEST_DOMAINS", "1-30")
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "3")
    seen: set[int] = set()
    for worker in range(3):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{worker}")
        domains = set(_domain_range())
        assert len(domains) == 10
        assert domains <= set(range(1, 31))
        assert seen.isdisjoint(domains)
        seen |= domains
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "30")
    with pytest.raises(ValueError, match="cannot be shared out"):
        _domain_range()
