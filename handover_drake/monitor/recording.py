"""A run's monitor page kept on disk, and played back to the page (`live --replay DIR`).

`MonitorRecorder(DIR)` is a publisher sink (like `server.MonitorServer`): each picture goes to
``DIR/frames/NNNNNN.jpg`` and a line to ``DIR/monitor.jsonl`` (the frame, its simulated time, the status
the page showed with it). `Tee` hands what is published to several sinks (the live page and a
recording). `replay(DIR, server, rate)` publishes a recording to a page at its simulated pace.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

RECORD = "monitor.jsonl"


class MonitorRecorder:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        (self.folder / "frames").mkdir(parents=True, exist_ok=True)
        self._log = open(self.folder / RECORD, "w")       # noqa: SIM115 - open for the run, closed by close()
        self._status: dict = {}
        self.frames = 0

    def publish_status(self, status: dict) -> None:
        self._status = dict(status)

    def publish_frame(self, jpeg: bytes, frame: int, info: dict | None = None) -> None:
        name = f"{int(frame):06d}.jpg"
        (self.folder / "frames" / name).write_bytes(jpeg)
        self._log.write(json.dumps({"frame": int(frame), "file": name, **(info or {}), "status": self._status},
                                   default=str) + "\n")
        self._log.flush()
        self.frames += 1

    def close(self) -> None:
        self._log.close()


class Tee:
    """Publishes to every sink given (None ones left out)."""

    def __init__(self, *sinks):
        self.sinks = [s for s in sinks if s is not None]

    def publish_frame(self, jpeg: bytes, frame: int, info: dict | None = None) -> None:
        for sink in self.sinks:
            sink.publish_frame(jpeg, frame, info)

    def publish_status(self, status: dict) -> None:
        for sink in self.sinks:
            sink.publish_status(status)


def read_recording(folder: str | Path) -> list[dict]:
    """The recording's lines, in order; a clear error when the folder holds none."""
    path = Path(folder) / RECORD
    if not path.is_file():
        raise FileNotFoundError(f"no monitor recording in {folder} (expected {RECORD}; write one with "
                                "`simulate --monitor-record DIR` or `live --monitor-record DIR`)")
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not lines:
        raise FileNotFoundError(f"{path} is empty")
    return lines


def replay(folder: str | Path, sink, rate: float = 1.0, sleep=time.sleep) -> int:
    """Publish a recording to `sink` at its simulated pace times `rate` (0: as fast as it goes); the
    number of pictures published."""
    folder = Path(folder)
    lines = read_recording(folder)
    last_t = None
    for line in lines:
        t = float(line.get("t_sim", 0.0))
        if rate > 0 and last_t is not None and t > last_t:
            sleep((t - last_t) / rate)
        last_t = t
        sink.publish_status({**line.get("status", {}), "replay": True})
        sink.publish_frame((folder / "frames" / line["file"]).read_bytes(), line["frame"], {"t_sim": t})
    return len(lines)
