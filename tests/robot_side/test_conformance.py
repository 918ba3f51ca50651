"""Every registered endpoint passes robot_side.conformance.check_endpoint."""

from __future__ import annotations

import pytest

from robot_side.conformance import check_endpoint
from robot_side.endpoints import ENDPOINTS, create_endpoint, load_class


@pytest.mark.parametrize("scheme", sorted(ENDPOINTS))
def test_registered_endpoint_conforms(scheme):
    module_name = ENDPOINTS[scheme].partition(":")[0]
    try:
        load_class(ENDPOINTS[scheme])
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        pytest.skip(f"{module_name} is not written yet")
    check_endpoint(create_endpoint(scheme))
