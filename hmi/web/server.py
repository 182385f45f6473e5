"""``hmi ui``: the workbench on the loopback address. The port: ``--port``, refused in one line
when busy; without it :data:`DEFAULT_PORT`, else the next free one (said). The first line on
standard output, flushed at once, is the address with this start's token."""

from __future__ import annotations

import errno
import socket
import sys

from starlette.applications import Starlette

from hmi.app.workbench import Workbench
from hmi.errors import HmiError
from hmi.web.api import routes
from hmi.web.security import Guard, new_token

DEFAULT_PORT = 8765
_TRY_PORTS = 20
HOST = "127.0.0.1"


def make_app(bench: Workbench, *, token: str, port: int):
    """The ASGI app: every route behind the guard."""
    return Guard(Starlette(routes=routes(bench)), token=token, port=port)


def bind(port: int | None) -> tuple[socket.socket, str | None]:
    """A listening socket on the loopback address, and a note when the default port was busy."""
    def attempt(p: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((HOST, p))
        except OSError:
            sock.close()
            raise
        sock.listen(64)
        return sock

    if port is not None:
        try:
            return attempt(port), None
        except OSError as exc:
            why = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise HmiError(f"port {port} is {why}: choose another --port, or leave it out to take a "
                           "free one") from None
    for p in range(DEFAULT_PORT, DEFAULT_PORT + _TRY_PORTS):
        try:
            return attempt(p), (None if p == DEFAULT_PORT else f"port {DEFAULT_PORT} is busy: using {p}")
        except OSError:
            continue
    raise HmiError(f"ports {DEFAULT_PORT}-{DEFAULT_PORT + _TRY_PORTS - 1} are all busy: give --port")


def serve(bench: Workbench, *, port: int | None, open_browser: bool) -> int:
    """Run the workbench until Ctrl-C or SIGTERM; everything released on the way out."""
    import uvicorn

    sock, note = bind(port)
    port = sock.getsockname()[1]
    token = new_token()
    url = f"http://{HOST}:{port}/?token={token}"
    print(url, flush=True)
    if note:
        print(note, file=sys.stderr, flush=True)
    config = uvicorn.Config(make_app(bench, token=token, port=port), log_level="warning",
                            ws="websockets-sansio", lifespan="off", access_log=False)
    server = uvicorn.Server(config)
    if open_browser:
        import threading
        import webbrowser

        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    try:
        server.run(sockets=[sock])
    finally:
        bench.close()
        sock.close()
    return 0
