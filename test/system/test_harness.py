"""The system tests' harness: what keeps two test sessions at once (CI's) apart."""

from __future__ import annotations

import pytest

from .harness import udp_port_range


def test_sessions_with_disjoint_domains_get_disjoint_udp_ports(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The domain ranges .ci/run hands out to three sessions give three disjoint port ranges,
    all inside 2000-7399 (below DDS's ports and the kernel's ephemeral ones)."""
    seen: set[int] = set()
    for domains in ("1-30", "34-63", "67-96", "0-101"):
        monkeypatch.setenv("DEA_TEST_DOMAINS", domains)
        ports = udp_port_range()
        assert ports.start >= 2000
        assert ports.stop <= 7400
        if domains != "0-101":
            assert seen.isdisjoint(ports), domains
            seen.update(ports)
