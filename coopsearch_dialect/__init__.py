"""The project's MAVLink dialect: common.xml plus the search-sensor and mesh messages.

Both sides import this package (the simulated vehicle in ``fake_autopilot`` and the
ground side); it holds no state of either. It provides

* ``mavlink``: the pymavlink-generated module (``coopsearch.py``, MAVLink 2, parses
  MAVLink 1 too); regenerate it with ``python -m coopsearch_dialect.regenerate``.
* :func:`connect`: a pymavlink connection that speaks this dialect, from any connection
  string both sides take (:mod:`.endpoints`: pymavlink forms, serial, MAVSDK URLs).
* :class:`ScanReceiver`: the ground-side half of reliable scan delivery: it
  acknowledges every COOPSEARCH_SCAN copy and reports each scan exactly once.
* :class:`ScanSender` (:mod:`.sender`): the sending half: numbers scans and repeats each
  with back-off until acknowledged.
* :mod:`.signing`: MAVLink 2 signing (the key file, signing what is sent, the check of
  what is received), and :mod:`.datagrams`: reading a UDP socket and parsing each
  datagram alone; both sides' links are built on them.

Message ids: COOPSEARCH_SCAN = 59100, COOPSEARCH_SCAN_ACK = 59101,
COOPSEARCH_SENSOR_STATUS = 59102; the onboard planners' mesh: COOPSEARCH_MESH_STATE =
59103 (leading a datagram, followed by its relayed COOPSEARCH_MESH_OBSERVATION = 59104 and
COOPSEARCH_MESH_RECORD = 59105 frames), COOPSEARCH_MESH_TICK = 59106 (a simulated mesh's
end of step) and COOPSEARCH_PLANNER_STATUS = 59107 (to the ground watching). The block
59100-59109 is allocated by no dialect in the mavlink/mavlink repository (its
``all.xml`` gives public dialects 52100 upwards and storm32 60000 upwards), so generic
tools built on common.xml see unknown-but-valid frames and carry on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from . import coopsearch as mavlink
from .sender import ScanSender

MSG_ID_SCAN = mavlink.MAVLINK_MSG_ID_COOPSEARCH_SCAN
MSG_ID_SCAN_ACK = mavlink.MAVLINK_MSG_ID_COOPSEARCH_SCAN_ACK
MSG_ID_SENSOR_STATUS = mavlink.MAVLINK_MSG_ID_COOPSEARCH_SENSOR_STATUS

__all__ = ["mavlink", "connect", "ScanReceiver", "ScanSender", "Scan", "MSG_ID_SCAN", "MSG_ID_SCAN_ACK",
           "MSG_ID_SENSOR_STATUS"]


def connect(device: str, source_system: int = 255, source_component: int = 190, **kwargs: Any):
    """Open a pymavlink connection (``mavutil.mavfile``) that speaks this dialect in MAVLink 2.

    ``device`` is a connection string such as ``udpin:127.0.0.1:14550``, ``tcp:HOST:5760``,
    ``/dev/ttyUSB0:57600`` or ``udp://:14540`` (MAVSDK's forms become pymavlink's); what
    :mod:`.endpoints` does not take (a log file, ``udpbcast:``) goes to pymavlink as it is.
    Extra keyword arguments go to ``mavutil.mavlink_connection``.
    """
    from pymavlink import mavutil

    from .endpoints import EndpointError, parse_endpoint

    try:
        spec = parse_endpoint(device)
    except EndpointError:
        pass
    else:
        device = spec.device if spec.kind == "serial" else str(spec)
        if spec.kind == "serial":
            kwargs["baud"] = spec.baud
    conn = mavutil.mavlink_connection(
        device, source_system=source_system, source_component=source_component, **kwargs
    )
    old = conn.mav
    mav = mavlink.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    mav.robust_parsing = True
    mav.callback, mav.callback_args, mav.callback_kwargs = old.callback, old.callback_args, old.callback_kwargs
    mav.send_callback = old.send_callback
    mav.send_callback_args, mav.send_callback_kwargs = old.send_callback_args, old.send_callback_kwargs
    conn.mav = mav
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


@dataclass(frozen=True)
class Scan:
    """One scan as the ground sees it (decoded COOPSEARCH_SCAN)."""

    system: int
    component: int
    session: int
    seq: int
    time_usec: int
    step: int
    cell_x: int
    cell_y: int
    lat: int
    lon: int
    alt: float
    value: float
    detection: int


@dataclass
class _Stream:
    session: int
    below: int = 0  # every seq < below has been delivered
    above: set[int] = field(default_factory=set)  # delivered seqs >= below
    announced: int = 0  # next_seq of the latest COOPSEARCH_SENSOR_STATUS
    step: int = 0  # step of that status

    def seen(self, seq: int) -> bool:
        return seq < self.below or seq in self.above

    def add(self, seq: int) -> None:
        self.above.add(seq)
        while self.below in self.above:
            self.above.discard(self.below)
            self.below += 1


class ScanReceiver:
    """Ground side of reliable scan delivery: ack every copy, deliver each scan once.

    Feed it every received message with :meth:`handle`; it returns a :class:`Scan` the
    first time a (system, component, session, seq) arrives and ``None`` for repeats and
    for other messages. Each COOPSEARCH_SCAN copy is acknowledged through ``mav`` (a
    pymavlink ``MAVLink`` object or connection whose ``mav`` attribute is one), because
    a lost ack makes the sensor send the scan again. COOPSEARCH_SENSOR_STATUS tells how
    many scans the sensor has made; :meth:`missing` says how many of those have not
    arrived yet (0 means: everything up to :meth:`step_of` is here).
    """

    def __init__(self, mav: Any = None) -> None:
        self.mav = mav
        self._streams: dict[tuple[int, int], _Stream] = {}
        self.delivered = 0
        self.duplicates = 0

    def ack_for(self, msg: Any) -> Any:
        """The COOPSEARCH_SCAN_ACK message that answers ``msg``."""
        return mavlink.MAVLink_coopsearch_scan_ack_message(
            msg.get_srcSystem(), msg.get_srcComponent(), msg.session, msg.seq
        )

    def _stream(self, key: tuple[int, int], session: int) -> _Stream:
        stream = self._streams.get(key)
        if stream is None or stream.session != session:
            stream = self._streams[key] = _Stream(session)
        return stream

    def missing(self, system: int, component: int | None = None) -> int:
        """Scans announced by the sensor(s) of ``system`` that have not been delivered."""
        n = 0
        for (sysid, comp), st in self._streams.items():
            if sysid == system and (component is None or comp == component):
                n += max(0, st.announced - st.below - sum(1 for s in st.above if s < st.announced))
        return n

    def step_of(self, system: int, component: int | None = None) -> int:
        """Latest world step the sensor(s) of ``system`` announced as complete."""
        steps = [st.step for (sysid, comp), st in self._streams.items()
                 if sysid == system and (component is None or comp == component)]
        return min(steps) if steps else 0

    def handle(self, msg: Any) -> Scan | None:
        """Process one message; acknowledge scans; return a new scan or ``None``."""
        if msg is None:
            return None
        mid = msg.get_msgId()
        if mid == MSG_ID_SENSOR_STATUS:
            st = self._stream((msg.get_srcSystem(), msg.get_srcComponent()), msg.session)
            st.announced = max(st.announced, msg.next_seq)
            st.step = max(st.step, msg.step)
            return None
        if mid != MSG_ID_SCAN:
            return None
        if self.mav is not None:
            mav = getattr(self.mav, "mav", self.mav)
            mav.send(self.ack_for(msg))
        return self.accept(msg)

    def accept(self, msg: Any) -> Scan | None:
        """Deduplicate without acknowledging (for callers that send acks themselves)."""
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        stream = self._stream(key, msg.session)
        if stream.seen(msg.seq):
            self.duplicates += 1
            return None
        stream.add(msg.seq)
        self.delivered += 1
        return Scan(
            system=key[0], component=key[1], session=msg.session, seq=msg.seq,
            time_usec=msg.time_usec, step=msg.step, cell_x=msg.cell_x, cell_y=msg.cell_y,
            lat=msg.lat, lon=msg.lon, alt=msg.alt, value=msg.value, detection=msg.detection,
        )
