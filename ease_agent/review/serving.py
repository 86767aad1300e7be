"""The .rrd files of a review over plain HTTP on 127.0.0.1, for the web viewer's `?url=`.

Why not Rerun's own gRPC proxy (`rerun FILE --web-viewer`): its address opens the viewer's welcome
page with no source, and its server kept one core at 100 % while it held a loaded file with no
viewer connected (measured: 999 of 1000 ticks in 10 s), beside everything else on a robot
computer. Over plain HTTP the viewer fetches each file once and nothing runs between requests.
The viewer is served from another port, so the answers carry `Access-Control-Allow-Origin`
(without it the browser refuses the fetch). Only the named files are served, never a folder."""

from __future__ import annotations

import http.server
import threading
import urllib.parse
from pathlib import Path


class _FileHandler(http.server.BaseHTTPRequestHandler):
    server: _FileServer

    def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
        path = self.server.files.get(urllib.parse.urlsplit(self.path).path)
        if path is None:
            self.send_error(404, "not one of the files of this review")
            return
        try:
            data = path.read_bytes()
        except OSError as exc:
            self.send_error(500, f"cannot read {path.name}: {exc}")
            return
        self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(len(data)))
        self.send_header("Access-Control-Allow-Origin", "*")
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        """Quiet: a review's terminal shows the address, not each request."""


class _FileServer(http.server.ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, port: int, files: dict[str, Path]) -> None:
        self.files = files
        super().__init__(("127.0.0.1", port), _FileHandler)


class FileServer:
    """Serves `files` at http://127.0.0.1:PORT/<n>/<name> (n: the file's place, so two files of
    one name from two sessions stay apart) until `close`. Port 0: any free port."""

    def __init__(self, files: list[Path], port: int = 0) -> None:
        routes = {f"/{i}/{urllib.parse.quote(path.name)}": path.resolve() for i, path in enumerate(files)}
        self._server = _FileServer(port, routes)
        self.port = self._server.server_address[1]
        self.urls = [f"http://127.0.0.1:{self.port}{route}" for route in routes]
        self._thread = threading.Thread(target=self._server.serve_forever, name="rrd-files", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()


def viewer_address(web_port: int, urls: list[str]) -> str:
    """The web viewer's address that opens `urls` (each one `url=` parameter, in order)."""
    query = urllib.parse.urlencode([("url", url) for url in urls])
    return f"http://127.0.0.1:{web_port}/?{query}"
