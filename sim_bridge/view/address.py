"""Where the view is served: ``[HOST:]PORT`` (without importing the server)."""

from __future__ import annotations

DEFAULT_HOST = "127.0.0.1"
DEFAULT_REPLAY_PORT = 8765  # coopsearch view DIR, unless --view says otherwise


class ViewError(Exception):
    """The view cannot be served: a malformed address, or one that cannot be bound."""


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (``[::1]:8765`` for IPv6) as (host, port); host 127.0.0.1 if none;
    port 0: any free one."""
    host, sep, port = str(text).strip().rpartition(":")
    host = host.strip("[]") if sep else DEFAULT_HOST
    if sep and not host:
        raise ViewError(f"{text!r}: [HOST:]PORT with a host before the colon")
    try:
        p = int(port)
    except ValueError:
        raise ViewError(f"{text!r}: not [HOST:]PORT, e.g. 8765 or 127.0.0.1:8765 "
                        "(port 0: any free one)") from None
    if not 0 <= p <= 65535:
        raise ViewError(f"{text!r}: the port must be in 0..65535")
    return host, p
