"""Who may drive ``bench serve``: the Host and Origin checks against DNS rebinding, and the optional token.

A web page cannot read from another origin, but it can send requests to one, and with DNS
rebinding (a name of the attacker's that first resolves to the attacker's server, then to
127.0.0.1) it can read the answers too. Both leave a trace the server can check:

- a rebinding page's requests carry its own name in ``Host``: a request whose ``Host`` is a
  name this server was not bound under is refused (403). An address (``127.0.0.1``,
  ``169.254.213.171``, ``[::1]``) is never a rebinding, since a page at an address has no name to
  rebind, and is accepted: the vendor's scripts send ``Host: <the module's address>``;
- a page's cross-origin request carries ``Origin``; one whose host differs from the request's
  ``Host`` is refused (403). Scripts (``requests``, curl, the vendor's examples) send no Origin.

The token (``bench serve --token``) is for a server others can reach: every REST call must
then carry it, as ``Authorization: Bearer TOKEN`` or as the query parameter ``?token=TOKEN``.
"""

from __future__ import annotations

import hmac
import ipaddress
import socket
from collections.abc import Iterable, Mapping
from urllib.parse import urlsplit

from bench.frontend.module import ApiError

__all__ = ["Access", "format_host", "is_loopback", "is_wildcard"]

#: Names that always mean this machine.
LOCAL_NAMES = frozenset({"localhost", "localhost.localdomain", "ip6-localhost", "ip6-loopback"})


def format_host(host: str) -> str:
    """``host`` as it stands in a URL or a ``host:port``: an IPv6 address in brackets (``[::1]``)."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def _address(text: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(text.strip("[]").split("%")[0])
    except ValueError:
        return None


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the server on this machine (127.0.0.0/8, ::1, localhost)."""
    address = _address(host)
    return host.lower() in LOCAL_NAMES if address is None else address.is_loopback


def is_wildcard(host: str) -> bool:
    """Whether ``host`` binds every interface (``0.0.0.0``, ``::``, or empty)."""
    address = _address(host)
    return host == "" or (address is not None and address.is_unspecified)


def _host_of(value: str) -> str:
    """The host part of a ``Host`` header value (``name:port``, ``[v6]:port``), lower case."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1:value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


class Access:
    """The rules for one server bound to ``host``.

    Parameters
    ----------
    host : str
        The address the server listens on (``--host``).
    token : str or None
        The token every call must carry; None: no token asked.
    extra_names : iterable of str
        More names the server answers to (the machine's own, when bound to every interface,
        are added by :meth:`for_host`).
    """

    def __init__(self, host: str, token: str | None = None, extra_names: Iterable[str] = ()) -> None:
        self.token = token
        self.names = frozenset({*LOCAL_NAMES, _host_of(format_host(host)), *(n.lower() for n in extra_names)})

    @classmethod
    def for_host(cls, host: str, token: str | None = None) -> Access:
        """The rules for ``host``; bound to every interface, the machine's names are accepted too."""
        names: list[str] = []
        if is_wildcard(host):
            names += [socket.gethostname(), socket.getfqdn()]
        return cls(host, token, [n for n in names if n])

    def check(self, headers: Mapping[str, str], query: Mapping[str, str]) -> None:
        """Refuse a request whose Host, Origin or token is not this server's.

        Raises
        ------
        ApiError
            403 for a foreign Host or Origin (the message does not echo them), 401 for a
            missing or wrong token.
        """
        host = headers.get("Host")
        if host is not None and not self._known(_host_of(host)):
            raise ApiError(403, "the Host header names another server (DNS rebinding is refused): "
                                "address this module by its address or localhost")
        origin = headers.get("Origin")
        if origin is not None and (host is None or _host_of(urlsplit(origin).netloc or "null") != _host_of(host)):
            raise ApiError(403, "cross-origin requests are refused (a web page may not drive the module)")
        if self.token is not None and not self._has_token(headers, query):
            raise ApiError(401, "this module needs its token: 'Authorization: Bearer TOKEN' or '?token=TOKEN'")

    def _known(self, host: str) -> bool:
        return _address(host) is not None or host in self.names

    def _has_token(self, headers: Mapping[str, str], query: Mapping[str, str]) -> bool:
        assert self.token is not None
        given = query.get("token")
        scheme, _, credentials = headers.get("Authorization", "").partition(" ")
        if given is None and scheme.lower() == "bearer":
            given = credentials.strip()
        # compare_digest: the time taken does not tell how much of a guess was right
        return given is not None and hmac.compare_digest(given.encode("utf-8", "surrogateescape"),
                                                        self.token.encode("utf-8", "surrogateescape"))
