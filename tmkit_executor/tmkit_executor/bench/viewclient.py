"""A headless viewer of ``tmkit view``: a websocket client speaking viser's protocol.

For the view's tests and benchmarks (many viewers at once, connect/disconnect
cycles).  It connects with viser's subprotocol, announces a camera (the server
counts a viewer as connected from its first camera message, as a browser sends
it), decodes what the server sends (zstd-compressed msgpack windows) into the
GUI elements it has (``label -> value``), and can move one of them as a user
would (a ``GuiUpdateMessage``).
"""

from __future__ import annotations

import threading
import time
from typing import Any

__all__ = ["ViewClient"]


def _ws_url(url: str) -> str:
    return "ws://" + url.split("://", 1)[-1]


class ViewClient:
    """One viewer; ``with ViewClient(url) as c: c.wait_for(...)``."""

    def __init__(self, url: str, timeout: float = 30.0):
        import msgspec
        import viser
        import websockets.sync.client as wsc
        import zstandard

        self._msgpack = msgspec.msgpack
        self._zstd = zstandard.ZstdDecompressor()
        self.ws = wsc.connect(
            _ws_url(url),
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            open_timeout=timeout,
            compression=None,
        )
        self.elements: dict[str, dict[str, Any]] = {}  # uuid -> {"type", "label", "value", ...}
        self.notifications: list[str] = []
        self.closed_code: int | None = None
        self.closed_reason = ""
        self._cv = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._send(
            {
                "type": "ViewerCameraMessage",
                "wxyz": [1.0, 0.0, 0.0, 0.0],
                "position": [1.0, -1.0, 1.0],
                "fov": 1.0,
                "near": 0.01,
                "far": 100.0,
                "image_height": 600,
                "image_width": 800,
                "look_at": [0.0, 0.0, 0.0],
                "up_direction": [0.0, 0.0, 1.0],
            }
        )

    # ------------------------------------------------------------------ wire
    def _send(self, msg: dict) -> None:
        self.ws.send(self._msgpack.encode(msg))

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            while True:
                raw = self.ws.recv()
                if isinstance(raw, str):
                    continue
                size = int.from_bytes(raw[8:16], "little")
                inner = self._msgpack.decode(self._zstd.decompress(raw[16 : 16 + size]))
                with self._cv:
                    for m in inner.get("messages", ()):
                        self._take(m)
                    self._cv.notify_all()
        except ConnectionClosed as e:
            with self._cv:
                rcvd = e.rcvd
                self.closed_code = rcvd.code if rcvd is not None else 1006
                self.closed_reason = rcvd.reason if rcvd is not None else ""
                self._cv.notify_all()
        except Exception:
            with self._cv:
                self.closed_code = self.closed_code or 1006
                self._cv.notify_all()

    def _take(self, m: dict) -> None:
        t = m.get("type", "")
        if t == "GuiUpdateMessage":
            el = self.elements.get(m.get("uuid", ""))
            if el is not None:
                el.update(m.get("updates", {}))
        elif t == "GuiRemoveMessage":
            self.elements.pop(m.get("uuid", ""), None)
        elif t == "NotificationMessage":
            props = m.get("props", {})
            self.notifications.append(f"{props.get('title', '')}: {props.get('body', '')}")
        elif t.startswith("Gui") and isinstance(m.get("props"), dict) and "uuid" in m:
            el = dict(m["props"])
            if "value" in m:
                el["value"] = m["value"]
            el["type"] = t
            self.elements[m["uuid"]] = el

    # ------------------------------------------------------------------ what a user sees and does
    def element(self, label: str) -> dict[str, Any] | None:
        with self._cv:
            for uuid, el in self.elements.items():
                if el.get("label") == label:
                    return {"uuid": uuid, **el}
        return None

    def markdown(self) -> list[str]:
        """The text of every markdown element of the panel."""
        with self._cv:
            return [
                str(el.get("_markdown", "")) for el in self.elements.values() if el.get("type") == "GuiMarkdownMessage"
            ]

    def value(self, label: str) -> Any:
        el = self.element(label)
        return None if el is None else el.get("value")

    def wait_for(self, pred, timeout: float = 30.0, what: str = "the view") -> None:
        deadline = time.monotonic() + timeout
        with self._cv:
            while not pred(self):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out waiting for {what}")
                self._cv.wait(min(left, 0.1))

    def wait_closed(self, timeout: float = 30.0) -> int:
        self.wait_for(lambda c: c.closed_code is not None, timeout, "the server to close the connection")
        return int(self.closed_code)  # type: ignore[arg-type]

    def set(self, label: str, value: Any) -> None:
        """Move a slider, tick a checkbox, type text, as a user in a browser would."""
        el = self.element(label)
        if el is None:
            raise KeyError(f"no GUI element {label!r}")
        with self._cv:
            if el["uuid"] in self.elements:
                self.elements[el["uuid"]]["value"] = value
        self._send({"type": "GuiUpdateMessage", "uuid": el["uuid"], "updates": {"value": value}})

    def click(self, label: str) -> None:
        self.set(label, True)

    def close(self) -> None:
        self.ws.close()
        self._reader.join(timeout=10)

    def __enter__(self) -> ViewClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
