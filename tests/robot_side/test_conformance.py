"""Every registered endpoint passes robot_side.conformance.check_endpoint."""

from __future__ import annotations

import pytest

from robot_side.conformance import check_endpoint
from robot_side.endpoints import ENDPOINTS, create_endpoint


@pytest.mark.parametrize("scheme", sorted(ENDPOINTS))
def test_registered_endpoint_conforms(scheme):
    if scheme == "naoqi":
        # A real Nao's endpoint, checked against the simulated Nao served over real libqi.
        pytest.importorskip("qi")
        from sim_bridge.naoqi_server import NaoqiSimServer

        with NaoqiSimServer(port=0) as server:
            check_endpoint(create_endpoint(server.naoqi_url))
        return
    check_endpoint(create_endpoint(scheme))
