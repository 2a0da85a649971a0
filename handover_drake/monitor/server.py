"""`MonitorServer`: the monitor page over plain HTTP and server-sent events, from the Python process.

Standard library only (`http.server`, one thread per connection). `GET /` is the page (`page.html`);
`GET /events` streams server-sent events: ``frame`` (the wrist camera's picture with the gaze dot and
heatmap, the candidates, the chosen object and part, the planned grasp and predicted hands, as a JPEG in
base64, with its number and the wall time it was made) and ``status`` (phase, selection, each stage's
time, what was said). The page posts what the person does: ``POST /command`` (the typed text),
``/cancel``, ``/confirm``, ``/again``, and ``/ack`` (a frame shown: its number), from which the server
measures the delay from a frame made to the picture on the person's screen (`delays_s`). Handlers given
to the constructor receive the actions; an action without a handler answers 404.
"""

from __future__ import annotations

import base64
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

MAX_BODY_BYTES = 4096


class MonitorServer:
    def __init__(self, host: str = "127.0.0.1", port: int = 0, on_command=None, on_cancel=None,
                 on_confirm=None, on_again=None, title: str = "handover_drake monitor"):
        self._actions = {"command": on_command, "cancel": on_cancel, "confirm": on_confirm, "again": on_again}
        self._page = resources.files("handover_drake.monitor").joinpath("page.html").read_text().replace(
            "{{TITLE}}", title)
        self._changed = threading.Condition()
        self._frame: dict | None = None
        self._status: dict = {}
        self._sequence = 0
        self._sent_wall: dict[int, float] = {}
        self.delays_s: list[float] = []
        self.actions: list[tuple[str, str]] = []      # (action, text) in the order they came
        self._closed = False
        self._httpd = ThreadingHTTPServer((host, port), self._handler())
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="monitor-page", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/"

    def publish_frame(self, jpeg: bytes, frame: int, info: dict | None = None) -> None:
        """A new picture (JPEG bytes) for the page; `frame` numbers it for the delay measure."""
        now = time.perf_counter()
        with self._changed:
            self._frame = {"frame": int(frame), "jpeg": base64.b64encode(jpeg).decode("ascii"), **(info or {})}
            self._sent_wall[int(frame)] = now
            if len(self._sent_wall) > 512:
                for key in sorted(self._sent_wall)[:256]:
                    del self._sent_wall[key]
            self._sequence += 1
            self._changed.notify_all()

    @property
    def available_actions(self) -> list[str]:
        return [name for name, handler in self._actions.items() if handler is not None]

    def publish_status(self, status: dict) -> None:
        """What the page shows beside the picture (phase, heard, object, part, reason, stages_s); the
        buttons it offers are the actions this server has handlers for."""
        status = {**status, "actions": self.available_actions}
        with self._changed:
            if status != self._status:
                self._status = status
                self._sequence += 1
                self._changed.notify_all()

    def close(self) -> None:
        with self._changed:
            self._closed = True
            self._changed.notify_all()
        self._httpd.shutdown()
        self._httpd.server_close()

    def _ack(self, frame: int) -> None:
        sent = self._sent_wall.get(frame)
        if sent is not None:
            self.delays_s.append(time.perf_counter() - sent)

    def _stream(self, write) -> None:
        """Server-sent events to one page until it goes or the server closes: each new picture and status."""
        seen, sent_frame, sent_status = -1, None, None
        while True:
            with self._changed:
                self._changed.wait_for(lambda seen=seen: self._closed or self._sequence != seen, timeout=5.0)
                if self._closed:
                    return
                seen, frame, status = self._sequence, self._frame, self._status
            chunks = []
            if frame is not None and frame is not sent_frame:
                chunks.append(f"event: frame\ndata: {json.dumps(frame)}\n\n")
                sent_frame = frame
            if status is not sent_status:
                chunks.append(f"event: status\ndata: {json.dumps(status, default=str)}\n\n")
                sent_status = status
            write("".join(chunks).encode() if chunks else b": keep-alive\n\n")

    def _post(self, action: str, text: str) -> tuple[int, bytes]:
        """What the page posted: an ack, or an action for its handler. (HTTP status, body)."""
        if action == "ack":
            try:
                self._ack(int(text))
            except ValueError:
                return 400, b"an ack is a frame number"
            return 204, b""
        handler = self._actions.get(action)
        if handler is None:
            return 404, f"no action {action!r} here".encode()
        self.actions.append((action, text))
        try:
            handler(text) if action == "command" else handler()
        except (ValueError, TypeError, RuntimeError) as error:   # the person's to fix, not a crash
            return 400, str(error).encode()
        return 204, b""

    def _handler(self):
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args) -> None:        # quiet: the run prints what matters
                pass

            def _send(self, code: int, body: bytes, kind: str = "text/plain") -> None:
                self.send_response(code)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:
                if self.path in ("/", "/index.html"):
                    self._send(200, server._page.encode(), "text/html; charset=utf-8")
                elif self.path == "/status":
                    self._send(200, json.dumps(server._status).encode(), "application/json")
                elif self.path == "/events":
                    self.send_response(200)
                    self.send_header("Content-Type", "text/event-stream")
                    self.send_header("Cache-Control", "no-store")
                    self.send_header("Connection", "close")
                    self.end_headers()

                    def write(data: bytes) -> None:
                        self.wfile.write(data)
                        self.wfile.flush()

                    try:
                        server._stream(write)
                    except (BrokenPipeError, ConnectionResetError):
                        return
                else:
                    self._send(404, b"not found")

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                if length > MAX_BODY_BYTES:
                    self._send(413, b"too long")
                    return
                text = self.rfile.read(length).decode("utf-8", "replace") if length else ""
                self._send(*server._post(self.path.strip("/"), text))

        return Handler
