"""The dashboard's static files (``static/``: HTML, JS, CSS shipped in the package, no CDN, no build
step) over plain HTTP, beside the WebSocket server; ``/config.json`` tells the page where that is."""
from __future__ import annotations

import json
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files

STATIC = files("obm_control.live") / "static"


class _Handler(SimpleHTTPRequestHandler):
    config: dict = {}

    def do_GET(self):  # noqa: N802 - http.server's name
        if self.path.split("?")[0] == "/config.json":
            body = json.dumps(self.config).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)
            return
        super().do_GET()

    def log_message(self, *args):       # quiet: the live command prints its own lines
        pass


class DashboardServer:
    """Serve :data:`STATIC` and ``/config.json`` (``config``) on ``host:port`` (0: any free port)."""

    def __init__(self, host: str, port: int, config: dict) -> None:
        handler = type("Handler", (_Handler,), {"config": dict(config)})
        self.httpd = ThreadingHTTPServer((host, port), partial(handler, directory=str(STATIC)))
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="dashboard-http", daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
