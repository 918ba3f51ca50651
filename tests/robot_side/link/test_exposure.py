"""What a bind address exposes, and the one line a command prints for it (robot_side.link.exposure),
for the served web viewer (robot_side.recording.viewer) and Zenoh listeners (robot_side.link.transport)."""

import argparse

import pytest
import zenoh

from robot_side.link.exposure import bind_host_argument, check_bind_host, local_host, reach_line
from robot_side.link.transport import listen_endpoints, listen_reach_line, make_config
from robot_side.recording.viewer import ViewerOptionError, ViewerOptions, browser_url, serve_web_reach_line


@pytest.mark.parametrize(("text", "host"), [("127.0.0.1", "127.0.0.1"), ("0.0.0.0", "0.0.0.0"), ("::", "::"),
                                            ("[::1]", "::1"), ("localhost", "127.0.0.1"), ("10.0.0.2", "10.0.0.2")])
def test_bind_takes_ip_addresses_and_localhost(text, host):
    assert check_bind_host(text) == host


@pytest.mark.parametrize("text", ["robot.local", "300.1.1.1", "", "127.0.0.1:9090"])
def test_bind_refuses_names_and_bad_addresses_naming_the_form(text):
    with pytest.raises(ValueError, match="expected an IP address: 127.0.0.1"):
        check_bind_host(text)
    with pytest.raises(argparse.ArgumentTypeError):
        bind_host_argument(text)
    with pytest.raises(ViewerOptionError, match="--bind"):
        ViewerOptions(serve_web=True, bind=text)


def test_reach_line_is_silent_on_loopback_and_says_where_from_otherwise():
    kw = {"risk": "with no authentication", "safely": "use an SSH tunnel"}
    assert reach_line("x", "127.0.0.1", **kw) is None and reach_line("x", "::1", **kw) is None
    wide = reach_line("the web viewer (HTTP port 9090)", "0.0.0.0", **kw)
    assert wide == ("the web viewer (HTTP port 9090) on 0.0.0.0: reachable from every machine that can reach "
                    "this one, with no authentication; use an SSH tunnel")
    assert "every machine that can reach 10.0.0.2" in reach_line("x", "10.0.0.2", **kw)
    assert local_host("0.0.0.0") == "127.0.0.1" and local_host("::") == "::1" and local_host("10.0.0.2") == "10.0.0.2"


def test_the_served_web_viewer_line_names_both_ports_and_the_tunnel():
    assert serve_web_reach_line(ViewerOptions(serve_web=True, web_port=9191, grpc_port=9877)) is None
    line = serve_web_reach_line(ViewerOptions(serve_web=True, web_port=9191, grpc_port=9877, bind="0.0.0.0"))
    assert "HTTP port 9191" in line and "port 9877" in line and "no authentication" in line
    assert "ssh -L 9191:127.0.0.1:9191 -L 9877:127.0.0.1:9877" in line and "secured Zenoh link" in line
    assert browser_url(ViewerOptions(serve_web=True, web_port=9191, grpc_port=9877)) == \
        "http://127.0.0.1:9191/?url=rerun%2Bhttp://127.0.0.1:9877/proxy"


def test_zenoh_listeners_beyond_loopback_say_so_plain_tcp_as_unauthenticated():
    assert listen_reach_line(make_config(listen=["tcp/127.0.0.1:7447"])) is None
    assert listen_reach_line(make_config(connect=["tcp/10.0.0.2:7447"])) is None  # a client listens on nothing
    wide = listen_reach_line(make_config(listen=["tcp/127.0.0.1:7447", "tcp/0.0.0.0:7448"]))
    assert wide.startswith("Zenoh on tcp/0.0.0.0:7448: reachable from every machine") and "no authentication" in wide
    # A configuration that names no listen endpoints gets Zenoh's own default: every interface.
    bare = zenoh.Config()
    assert listen_endpoints(bare) == ["tcp/[::]:0"]
    assert "tcp/[::]:0" in listen_reach_line(bare)


def test_a_mutual_tls_listener_is_reported_as_secured():
    conf = make_config(listen=["tls/0.0.0.0:7447"])
    assert "no authentication" in listen_reach_line(conf)  # TLS without client certificates
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
    line = listen_reach_line(conf)
    assert line.startswith("Zenoh (secured) on tls/0.0.0.0:7447") and "certificate of its CA" in line
