"""Reading the records of an MCAP file that may be cut short (no summary relied on)."""

from __future__ import annotations

import struct
import zlib

from .errors import BagError

__all__ = ["mcap_scan"]

_MAGIC = b"\x89MCAP0\r\n"


def mcap_scan(
    data: bytes,
) -> tuple[dict[int, tuple[str, str, str]], dict[int, tuple[int, str, str, bytes]], list[tuple[int, int, bytes]], int]:
    """Parse an MCAP file without relying on its summary.

    Returns schemas {id: (name, encoding, text)}, channels {id: (schema, topic,
    encoding, metadata)}, messages [(channel, log_time, data)] and the offset where
    the intact records end.
    """
    if not data.startswith(_MAGIC):
        raise BagError("not an MCAP file (bad magic)")
    schemas: dict[int, tuple[str, str, str]] = {}
    channels: dict[int, tuple[int, str, str, bytes]] = {}
    messages: list[tuple[int, int, bytes]] = []

    def rstr(buf: bytes, off: int) -> tuple[str, int]:
        (n,) = struct.unpack_from("<I", buf, off)
        return buf[off + 4 : off + 4 + n].decode(), off + 4 + n

    def records(buf: bytes, off: int, end: int, top: bool) -> int:
        while off + 9 <= end:
            op = buf[off]
            (length,) = struct.unpack_from("<Q", buf, off + 1)
            body_start = off + 9
            body_end = body_start + length
            if body_end > end:
                return off  # truncated record
            body = buf[body_start:body_end]
            if op == 0x03:
                (sid,) = struct.unpack_from("<H", body, 0)
                name, o = rstr(body, 2)
                enc, o = rstr(body, o)
                (n,) = struct.unpack_from("<I", body, o)
                schemas[sid] = (name, enc, body[o + 4 : o + 4 + n].decode())
            elif op == 0x04:
                cid, sid = struct.unpack_from("<HH", body, 0)
                topic, o = rstr(body, 4)
                enc, o = rstr(body, o)
                (n,) = struct.unpack_from("<I", body, o)
                channels[cid] = (sid, topic, enc, body[o + 4 : o + 4 + n])
            elif op == 0x05:
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body, 0)
                messages.append((cid, log_time, body[22:]))
            elif op == 0x06 and top:
                _s, _e, usize, crc = struct.unpack_from("<QQQI", body, 0)
                comp, o = rstr(body, 28)
                (csize,) = struct.unpack_from("<Q", body, o)
                payload = body[o + 8 : o + 8 + csize]
                raw = _decompress(comp, payload, usize)
                if len(raw) != usize or (crc and zlib.crc32(raw) != crc):
                    return off
                records(raw, 0, len(raw), False)
            elif op == 0x0F or op == 0x02:  # data end / footer: the rest is the summary
                return off if top else body_end
            off = body_end
        return off

    end = records(data, len(_MAGIC), len(data), True)
    return schemas, channels, messages, end


def _decompress(comp: str, payload: bytes, size: int) -> bytes:
    if comp == "":
        return payload
    if comp == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return zstd.decompress(payload)
    if comp == "lz4":
        from lz4.frame import decompress  # type: ignore[import-untyped]

        return decompress(payload)
    raise BagError(f"unsupported MCAP chunk compression {comp!r}")
