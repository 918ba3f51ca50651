"""Which endpoint class serves which ``--endpoint`` URL: an explicit table of lazy imports.

Nothing registers itself by being imported; adding an endpoint is adding a row here.
"""

from __future__ import annotations

import inspect
from typing import Any

from robot_side.endpoints.protocol import RobotEndpoint
from robot_side.common.lazy import resolve

# scheme -> "module:Class". The class is built as Class(**options) where options come
# from the daemon config's [endpoint] table plus what the URL carries (host, port).
ENDPOINTS: dict[str, str] = {
    "standin": "robot_side.endpoints.standin:StandInEndpoint",
    "sim": "sim_bridge.sim_endpoint:SimNaoEndpoint",
    "naoqi": "robot_side.endpoints.naoqi.endpoint:NaoqiEndpoint",
    "naoqis": "robot_side.endpoints.naoqi.endpoint:NaoqiEndpoint",
    "lola": "robot_side.endpoints.lola.endpoint:LolaEndpoint",
}


# scheme -> the URL forms it accepts, for error messages and help.
URL_FORMS: dict[str, str] = {
    "standin": "standin",
    "sim": "sim",
    "naoqi": "naoqi://HOST[:PORT]",
    "naoqis": "naoqis://HOST[:PORT]",
    "lola": "lola[:///PATH]",
}


def url_forms() -> str:
    """The accepted ``--endpoint`` forms, e.g. ``standin, sim, naoqi://HOST[:PORT]``."""
    return ", ".join(URL_FORMS.get(scheme, scheme) for scheme in ENDPOINTS)


def load_class(spec: str) -> type:
    return resolve(spec, what="endpoint")


def scheme_of(url: str) -> str:
    return url.split("://", 1)[0] if "://" in url else url


def endpoint_options(scheme: str) -> tuple[str, ...]:
    """The keyword arguments the endpoint class of ``scheme`` takes: the keys ``[endpoint.options]`` may set."""
    parameters = inspect.signature(load_class(ENDPOINTS[scheme]).__init__).parameters.values()
    return tuple(p.name for p in parameters if p.kind is inspect.Parameter.KEYWORD_ONLY and p.name != "url")


def create_endpoint(url: str, options: dict[str, Any] | None = None) -> RobotEndpoint:
    """Build (not yet enter) the endpoint named by ``url``, e.g. ``sim`` or ``standin``."""
    scheme = scheme_of(url)
    if scheme not in ENDPOINTS:
        raise ValueError(f"unknown endpoint {url!r}; known: {', '.join(sorted(ENDPOINTS))}")
    opts = dict(options or {})
    if "://" in url:
        opts["url"] = url
    return load_class(ENDPOINTS[scheme])(**opts)
