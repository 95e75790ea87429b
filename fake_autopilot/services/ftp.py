"""MAVLink FTP: not implemented, every request is answered with a NAK at once.

MAVProxy and QGroundControl try FTP first for parameters and missions; an immediate
NAK (error ``UnknownCommand``) makes them fall back to the parameter and mission
protocols without waiting for their FTP timeouts.
"""

from __future__ import annotations

import struct
from typing import Any

from coopsearch_dialect import mavlink as mav

from . import Service

RSP_NAK = 129
ERR_UNKNOWN_COMMAND = 7


class FtpService(Service):
    """Answers FILE_TRANSFER_PROTOCOL with NAK."""

    def handlers(self):
        return {"FILE_TRANSFER_PROTOCOL": self.on_ftp}

    def on_ftp(self, msg: Any) -> None:
        payload = bytes(msg.payload)
        if len(payload) < 12:
            self.v.stats["rx_invalid_field"] += 1
            return
        seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
        hdr = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, RSP_NAK, 1, opcode, 0, 0, 0)
        body = hdr + bytes([ERR_UNKNOWN_COMMAND])
        body = body + bytes(251 - len(body))
        self.send(mav.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(body)))
        self.v.stats["ftp_nak"] += 1
