"""The viewing test's HTTP server: waitress (its asynchronous loop reads requests and writes
responses, a pool of threads runs the app), set up for a public panel:

- many connections: a limit of ``connections`` (default 2000; the file-descriptor limit is raised
  to fit) instead of waitress's 100, polled with ``poll()`` (``select()`` stops at 1024), so about a
  hundred real browsers, each holding two to six keep-alive connections, do not fill it;
- idle keep-alive connections closed after ``idle_timeout`` seconds (default 15; waitress's is 120,
  the time a browser's idle connection otherwise holds a slot);
- slow clients: a request whose headers and body have not all arrived ``request_timeout``
  seconds (default 10) after its first byte is dropped: a client that trickles a header line every
  few seconds (slowloris) is never idle, so the idle timeout alone would not close it;
- at most ``per_client`` connections (default 32) from one address; more are closed on accept;
- bodies over ``max_body`` bytes (default 64 KiB) refused with 413 on their Content-Length, before
  they are read (waitress's default reads up to 1 GiB), headers over 16 KiB likewise.

Behind a reverse proxy (TLS), give its address as ``trusted_proxy``: the client address (for the
per-client limits of the app) and the scheme come from its X-Forwarded-For/-Proto headers; the
connection limits then see only the proxy, which must limit slow clients itself."""

from __future__ import annotations

import logging
import resource
import time
from collections import Counter
from dataclasses import dataclass

log = logging.getLogger("vsynth.abtest.server")


@dataclass
class Limits:
    connections: int = 2000
    per_client: int = 32
    idle_timeout: int = 15
    request_timeout: float = 10.0
    max_body: int = 65536
    max_header: int = 16384
    threads: int = 8


def raise_fd_limit(wanted: int) -> int:
    """Raise the soft limit of open files towards ``wanted`` (within the hard limit); returns it."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    target = wanted if hard == resource.RLIM_INFINITY else min(wanted, hard)
    if soft != resource.RLIM_INFINITY and soft < target:
        resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
        soft = target
    return soft


def create_server(app, host: str, port: int, limits: Limits | None = None, trusted_proxy: str | None = None):
    """A waitress server of ``app`` with the limits above (not yet running: call ``.run()``)."""
    from waitress.channel import HTTPChannel
    from waitress.server import TcpWSGIServer
    from waitress.server import create_server as waitress_server

    limits = limits or Limits()
    fds = raise_fd_limit(limits.connections + 256)
    connections = min(limits.connections, max(64, fds - 128))
    if connections < limits.connections:
        log.warning("open-file limit %d: at most %d connections (asked for %d)", fds, connections, limits.connections)

    class Channel(HTTPChannel):
        """A channel that notes when the request it is reading began."""

        request_began: float | None = None

        def received(self, data):
            if self.request is None and data:
                self.request_began = time.monotonic()
            out = super().received(data)
            if self.request is None:
                self.request_began = None  # every request read so far is complete
            return out

    def maintenance(self, now):
        TcpWSGIServer.maintenance(self, now)
        cutoff = time.monotonic() - limits.request_timeout
        dropped = 0
        for channel in list(self.active_channels.values()):
            began = getattr(channel, "request_began", None)
            if began is not None and began < cutoff and not channel.will_close:
                channel.will_close = True  # a request still arriving after request_timeout
                dropped += 1
        if dropped:
            log.warning(
                "closed %d connection(s) whose request took over %.0f s to arrive", dropped, limits.request_timeout
            )

    def handle_accept(self):
        try:
            v = self.accept()
            if v is None:
                return
            conn, addr = v
        except OSError:
            return
        peer = addr[0] if isinstance(addr, tuple) else str(addr)
        open_from = Counter(_peer(c) for c in list(self.active_channels.values()))
        if open_from[peer] >= limits.per_client:
            conn.close()
            now = time.monotonic()
            if now - getattr(self, "_last_refusal_log", 0) > 10:
                self._last_refusal_log = now
                log.warning("refused connections from %s: %d open (the limit per client)", peer, open_from[peer])
            return
        self.set_socket_options(conn)
        self.channel_class(self, conn, self.fix_addr(addr), self.adj, map=self._map)

    kw = {}
    if trusted_proxy:
        kw = {
            "trusted_proxy": trusted_proxy,
            "trusted_proxy_headers": {"x-forwarded-for", "x-forwarded-proto", "x-forwarded-host"},
            "clear_untrusted_proxy_headers": True,
        }
    server = waitress_server(
        app,
        host=host,
        port=port,
        threads=limits.threads,
        connection_limit=connections,
        channel_timeout=limits.idle_timeout,
        cleanup_interval=1,
        max_request_body_size=limits.max_body,
        max_request_header_size=limits.max_header,
        asyncore_use_poll=True,
        backlog=2048,
        ident="vsynth-abtest",
        **kw,
    )
    for s in _servers(server):
        s.channel_class = Channel
        s.maintenance = maintenance.__get__(s)
        s.handle_accept = handle_accept.__get__(s)
    return server


def _peer(channel) -> str:
    addr = getattr(channel, "addr", None)
    return addr[0] if isinstance(addr, tuple) else str(addr)


def _servers(server) -> list:
    """The listening servers of waitress's create_server (one, or a multi-socket wrapper)."""
    if hasattr(server, "active_channels"):
        return [server]
    return [s for s in server.map.values() if hasattr(s, "active_channels")]
