"""`bench serve` against hostile clients (issue 22, D22): bodies it cannot use, half-open requests,
probes for files, DNS rebinding, the token, IPv6 URLs.

Servers run in a thread of the test process on free loopback ports, stopped after each test;
the half-open cases use a short request timeout and wait for the server to close the socket
(a generous socket timeout fails the test instead of hanging it).
"""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest
import requests
from lanxi_client import TIMEOUT_S, Rest

from bench.frontend.access import Access, format_host, is_loopback, is_wildcard
from bench.frontend.module import Module
from bench.frontend.server import MAX_BODY_BYTES, BackgroundServer
from bench.stand.settings import RunSettings

SETTINGS = RunSettings(seed=3, duration=0.4, sample_rate=8192.0)


@pytest.fixture
def serve():
    """``serve(**options)``: a server in a thread; every one started is stopped after the test."""
    started = []

    def start(host: str = "127.0.0.1", **options) -> BackgroundServer:
        options.setdefault("realtime", False)
        server = BackgroundServer(Module(SETTINGS), host=host, **options).__enter__()
        started.append(server)
        return server

    yield start
    for server in started:
        server.__exit__(None, None, None)


def error_of(response: requests.Response, status: int) -> str:
    """The JSON error's message of a refusal with ``status``."""
    assert response.status_code == status, (response.status_code, response.text)
    message = response.json()["error"]["message"]
    assert isinstance(message, str) and message
    return message


def configuring(rest: Rest) -> None:
    rest.call("PUT", "/rest/rec/open")
    rest.call("PUT", "/rest/rec/create")


# --- bodies it cannot use are 4xx with a JSON error, never a 500 --------------------------------

@pytest.mark.parametrize("path", ["/rest/rec/channels/input", "/vibrobench/settings"])
@pytest.mark.parametrize("body, status, words", [
    (b"[" * 10**5 + b"]" * 10**5, 400, "nested too deeply"),
    (b'{"channels": ' + b"[" * 10**5 + b"]" * 10**5 + b"}", 400, "nested too deeply"),
    (b"{not json", 400, "not JSON"),
    (b'{"a": "\xff\xfe"}', 400, "not JSON"),
    (b" " * (MAX_BODY_BYTES + 1), 413, ""),
], ids=["nested-1e5", "nested-in-object", "not-json", "not-utf8", "over-1MiB"])
def test_a_body_the_server_cannot_use_is_a_4xx_with_a_json_error(serve, path, body, status, words):
    server = serve()
    configuring(Rest(server.url))
    response = requests.put(server.url + path, data=body, timeout=TIMEOUT_S,
                            headers={"Content-Type": "application/json"})
    assert words in error_of(response, status)
    assert requests.get(server.url + "/rest/rec/module/info", timeout=TIMEOUT_S).status_code == 200  # goes on


# --- half-open requests are dropped ------------------------------------------------------------

def _closed_by_server(sock: socket.socket) -> bytes:
    """What the server sent before it closed ``sock`` (a hang past the socket's timeout fails)."""
    sock.settimeout(60)
    received = b""
    while chunk := sock.recv(65536):
        received += chunk
    return received


@pytest.mark.parametrize("sent", [b"", b"GET /rest/rec/module/info HTTP/1.1\r\nHost: 127.0.0.1\r\n"],
                         ids=["nothing", "half-a-head"])
def test_a_connection_that_never_finishes_its_head_is_closed(serve, sent):
    server = serve(request_timeout_s=0.3)
    with socket.create_connection(("127.0.0.1", server.server.http_port), timeout=60) as sock:
        sock.sendall(sent)
        assert b"200 OK" not in _closed_by_server(sock)
    assert requests.get(server.url + "/rest/rec/module/info", timeout=TIMEOUT_S).status_code == 200


def test_a_half_head_after_a_first_request_is_closed(serve):
    server = serve(request_timeout_s=0.3)
    with socket.create_connection(("127.0.0.1", server.server.http_port), timeout=60) as sock:
        sock.sendall(b"GET /rest/rec/module/info HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\nGET /rest/rec/onchange HTTP/1.1\r\n")
        assert _closed_by_server(sock).count(b"HTTP/1.1 200") == 1  # the first answered, then dropped


def test_a_body_that_never_arrives_is_a_408(serve):
    server = serve(request_timeout_s=0.3)
    configuring(Rest(server.url))
    with socket.create_connection(("127.0.0.1", server.server.http_port), timeout=60) as sock:
        sock.sendall(b"PUT /vibrobench/settings HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 100\r\n\r\n{\"seed\": ")
        assert b"HTTP/1.1 408" in _closed_by_server(sock)


# --- profiles: the shipped names and the server's own, nothing else -----------------------------

def test_a_profile_path_is_refused_without_saying_whether_it_exists(serve, tmp_path):
    real = tmp_path / "real.toml"
    real.write_text("[geometry]\nhole_radius = 0.001\n")
    rest = Rest(serve().url)
    messages = set()
    for probe in (str(real), str(tmp_path / "missing.toml"), "/etc/passwd.toml", "../../x.toml"):
        message = error_of(requests.put(rest.url + "/vibrobench/settings", json={"profile": probe},
                                        timeout=TIMEOUT_S), 400)
        assert "is not one this module offers" in message and "lab" in message
        messages.add(message.split(" is not one", 1)[1])  # what follows the echoed value
    assert len(messages) == 1  # the same words for a file that exists and one that does not
    assert rest.call("PUT", "/vibrobench/settings", json={"profile": "paper"}).json()["profile"] == "paper"


# --- Host and Origin: no DNS rebinding, no cross-origin page -------------------------------------

@pytest.mark.parametrize("host, status", [
    ("evil.example", 403), ("evil.example:8080", 403), ("127.0.0.1.evil.example", 403),
    ("127.0.0.1", 200), ("127.0.0.1:{port}", 200), ("localhost:{port}", 200), ("LOCALHOST", 200),
    ("169.254.213.171", 200), ("[::1]:{port}", 200),  # an address is never a rebinding: the vendor's scripts
])
def test_the_host_header_must_name_this_server(serve, host, status):
    server = serve()
    response = requests.get(server.url + "/rest/rec/module/info", timeout=TIMEOUT_S,
                            headers={"Host": host.format(port=server.server.http_port)})
    if status == 200:
        assert response.status_code == 200, response.text
    else:
        message = error_of(response, 403)
        assert "rebinding" in message and "evil" not in message


def test_a_cross_origin_request_is_refused(serve):
    server = serve()
    port = server.server.http_port
    for origin in ("http://evil.example", "http://169.254.1.1", "null"):
        response = requests.post(server.url + "/rest/rec/measurements", headers={"Origin": origin},
                                 timeout=TIMEOUT_S)
        assert "cross-origin" in error_of(response, 403)
    same = requests.get(server.url + "/rest/rec/module/info", headers={"Origin": f"http://127.0.0.1:{port}"},
                        timeout=TIMEOUT_S)
    assert same.status_code == 200


def test_bound_to_every_interface_the_machines_names_are_accepted():
    access = Access.for_host("0.0.0.0")
    access.check({"Host": f"{socket.gethostname()}:80"}, {})
    with pytest.raises(Exception, match="rebinding"):
        access.check({"Host": "evil.example"}, {})
    Access("myhost.lab").check({"Host": "MYHOST.lab:8080"}, {})  # --host given as a name


# --- the token ----------------------------------------------------------------------------------

def test_with_a_token_every_call_must_carry_it(serve):
    server = serve(token="s3cret")
    info = server.url + "/rest/rec/module/info"
    for kwargs in ({}, {"headers": {"Authorization": "Bearer wrong"}}, {"params": {"token": "s3cre"}}):
        assert "token" in error_of(requests.get(info, timeout=TIMEOUT_S, **kwargs), 401)
    assert requests.get(info, headers={"Authorization": "Bearer s3cret"}, timeout=TIMEOUT_S).status_code == 200
    assert requests.get(info, params={"token": "s3cret"}, timeout=TIMEOUT_S).status_code == 200
    assert requests.get(server.url + "/no/such/path", timeout=TIMEOUT_S).status_code == 401  # nothing is told


def test_an_empty_token_is_bad_input():
    result = subprocess.run([sys.executable, "-m", "bench", "serve", "--port", "0", "--token", ""],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "--token" in result.stderr


# --- addresses ------------------------------------------------------------------------------------

def _has_ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _has_ipv6_loopback(), reason="no IPv6 loopback here")
def test_an_ipv6_host_is_bracketed_in_the_url_and_served(serve):
    server = serve(host="::1")
    assert server.url.startswith("http://[::1]:")
    assert requests.get(server.url + "/rest/rec/module/info", timeout=TIMEOUT_S).status_code == 200


def test_address_helpers():
    assert format_host("::1") == "[::1]" and format_host("[::1]") == "[::1]" and format_host("10.0.0.1") == "10.0.0.1"
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.0.0.2")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    assert is_wildcard("0.0.0.0") and is_wildcard("::") and not is_wildcard("127.0.0.1")
