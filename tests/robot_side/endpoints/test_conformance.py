"""Every registered endpoint passes robot_side.endpoints.conformance.check_endpoint."""

from __future__ import annotations

import pytest

from robot_side.endpoints.conformance import check_endpoint
from robot_side.endpoints.table import ENDPOINTS, create_endpoint


@pytest.mark.parametrize("scheme", sorted(ENDPOINTS))
def test_registered_endpoint_conforms(scheme, lola_socket_path, monkeypatch):
    if scheme == "naoqi":
        # A real Nao's endpoint, checked against the simulated Nao served over real libqi.
        pytest.importorskip("qi")
        from sim_bridge.servers.naoqi import NaoqiSimServer

        with NaoqiSimServer(port=0) as server:
            check_endpoint(create_endpoint(server.naoqi_url))
        return
    if scheme == "naoqis":
        # NAOqi 2.9: the same simulated Nao behind its TLS front door, the session authenticated.
        pytest.importorskip("qi")
        from sim_bridge.servers.auth_gate import AuthGate
        from sim_bridge.servers.naoqi import NaoqiSimServer

        with NaoqiSimServer(port=0) as server, AuthGate(backend_port=server.port, user="nao", token="pw") as gate:
            monkeypatch.setenv("MRMC_NAOQI_PASSWORD", "pw")
            check_endpoint(create_endpoint(f"naoqis://127.0.0.1:{gate.port}"))
        return
    if scheme == "lola":
        # A Nao V6 under LoLA: its endpoint (and bridge process) against the simulated Nao on a LoLA socket.
        from sim_bridge.servers.lola import LolaSimServer

        with LolaSimServer(socket_path=str(lola_socket_path)) as server:
            check_endpoint(create_endpoint(f"lola://{lola_socket_path}"))
        assert server.wrong_maps == 0 and server.missed_answers == 0
        return
    check_endpoint(create_endpoint(scheme))


def test_lola_endpoint_conforms_on_the_uncertain_world(lola_socket_path):
    """The LoLA endpoint against the simulator's default uncertainty (servo play, sensor noise, pushes)."""
    from sim_bridge.servers.lola import LolaSimServer

    with LolaSimServer(socket_path=str(lola_socket_path), sim_options={"uncertainty": "default", "seed": 3}):
        check_endpoint(create_endpoint(f"lola://{lola_socket_path}"))
