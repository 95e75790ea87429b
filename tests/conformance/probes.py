"""The scripted exchanges: a registry of probes, run in order against one vehicle.

Each probe is a function ``probe(t, rec, ctx)`` registered with :func:`probe`; it sends
what the project's ground (mission_ctrl.link.action, .telemetry, control.team), MAVSDK or
MAVProxy send, and writes what the vehicle answered into ``rec`` as plain strings:

- ``rec.exact(row, value)``: deterministic, compared fake vs real as is and checked
  against docs/conformance.md;
- ``rec.rough(row, hz)``: a rate in messages per heartbeat (1 Hz of simulated time on
  every stack, so independent of the speedup), compared within a factor (:data:`RATE_FACTOR`);
- ``rec.info(row, value)``: shown in the table, not compared (timing, what one stack has
  and the ground does not use).

The probes share one vehicle, so their order is their precondition: each says what it
expects and leaves. ``ctx`` carries what a later probe needs (the home altitude).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav
from mission_ctrl.link import action, telemetry
from mission_ctrl.link.flavours import Flavour, FlavourError, flavour_named

from .link import NO_ANSWER, ProbeLink, enum_name, flag_names, result_name
from .targets import Target

RATE_FACTOR = 2.5  # rough rates agree when within this factor of each other
BEATS = 8  # heartbeats a rate is measured over
# what the ground, MAVSDK and MAVProxy read from a vehicle's streams
GROUND_MESSAGES = ("HEARTBEAT", "SYS_STATUS", "GLOBAL_POSITION_INT", "EXTENDED_SYS_STATE",
                   "MISSION_CURRENT", "HOME_POSITION", "ATTITUDE", "GPS_RAW_INT", "VFR_HUD",
                   "BATTERY_STATUS", "LOCAL_POSITION_NED", "SYSTEM_TIME")
CAPABILITIES = ("MISSION_INT", "COMMAND_INT", "MAVLINK2", "MISSION_FENCE", "MISSION_RALLY",
                "FLIGHT_TERMINATION", "SET_POSITION_TARGET_GLOBAL_INT", "PARAM_ENCODE_BYTEWISE",
                "PARAM_ENCODE_C_CAST")
UNKNOWN_COMMAND = 31999  # no MAV_CMD has this number
ALTITUDE = 10.0  # m above home the probes fly at
MISSION, FENCE, RALLY = mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY


@dataclass
class Record:
    """What one vehicle answered: row name -> value, in three kinds (see the module doc)."""

    exact_rows: dict[str, str] = field(default_factory=dict)
    rough_rows: dict[str, float] = field(default_factory=dict)
    info_rows: dict[str, str] = field(default_factory=dict)
    prefix: str = ""
    durations: dict[str, float] = field(default_factory=dict)  # wall s per probe

    def exact(self, row: str, value: Any) -> None:
        self.exact_rows[f"{self.prefix}{row}"] = str(value)

    def rough(self, row: str, hz: float) -> None:
        self.rough_rows[f"{self.prefix}{row}"] = float(hz)

    def info(self, row: str, value: Any) -> None:
        self.info_rows[f"{self.prefix}{row}"] = str(value)

    def rows(self) -> list[str]:
        return list({**self.exact_rows, **self.rough_rows, **self.info_rows})


@dataclass(frozen=True)
class Probe:
    name: str
    aspect: str  # one line: what it scripts
    run: Callable[[Target, Record, dict], None]


PROBES: list[Probe] = []


def probe(name: str, aspect: str) -> Callable[[Callable[[Target, Record, dict], None]], Callable]:
    """Decorator: register a probe; probes run in registration order."""

    def register(fn: Callable[[Target, Record, dict], None]) -> Callable:
        if any(p.name == name for p in PROBES):
            raise ValueError(f"probe {name!r} registered twice")
        PROBES.append(Probe(name, aspect, fn))
        return fn

    return register


def run_probes(t: Target, only: tuple[str, ...] | None = None) -> Record:
    """Every probe (or those named) against one vehicle, in order, into one record. A
    probe that raises is recorded as such (the vehicle may have died) and the rest run."""
    rec, ctx = Record(), {"home_amsl": t.home[2]}
    durations = rec.durations
    for p in PROBES:
        if only is not None and p.name not in only:
            continue
        rec.prefix = f"{p.name}: "
        t0 = time.monotonic()
        try:
            p.run(t, rec, ctx)
        except Exception as e:  # noqa: BLE001 - recorded and compared like any answer
            rec.exact("probe error", f"{type(e).__name__}: {e}")
        durations[p.name] = time.monotonic() - t0
    rec.prefix = ""
    return rec


# -- helpers ---------------------------------------------------------------------------------
def ground_flavour(t: Target) -> Flavour:
    return flavour_named(t.flavour)


def mode_text(t: Target, hb: Any) -> str:
    return NO_ANSWER if hb is None else ground_flavour(t).mode_name(hb.custom_mode)


def armed(hb: Any) -> bool:
    return hb is not None and bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def custom_mode_of(t: Target, mode: str) -> int | None:
    """The custom_mode the ground expects in the heartbeat for a generic mode."""
    try:
        _, p2, p3 = ground_flavour(t).set_mode_params(mode)
    except FlavourError:
        return None
    return int(p2) << 16 | int(p3) << 24 if t.flavour == "px4" else int(p2)


def set_mode(t: Target, mode: str) -> tuple[str, str]:
    """DO_SET_MODE as the ground sends it; (the ACK's result, the mode read back)."""
    try:
        params = ground_flavour(t).set_mode_params(mode)
    except FlavourError:
        return "no such mode", "-"
    ack = t.link.command(mav.MAV_CMD_DO_SET_MODE, *params)
    want = custom_mode_of(t, mode)
    hb = t.link.settled_heartbeat(lambda h: h.custom_mode == want, timeout=6.0)
    return result_name(ack), mode_text(t, hb)


def arm(t: Target) -> str:
    return result_name(t.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0))


def disarm(t: Target) -> str:
    return result_name(t.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0))


def armed_after(t: Target, want: bool) -> str:
    """The armed flag of the heartbeats that follow (``armed``/``disarmed``)."""
    hb = t.link.settled_heartbeat(lambda h: armed(h) == want, timeout=6.0)
    return NO_ANSWER if hb is None else ("armed" if armed(hb) else "disarmed")


def takeoff(t: Target, ctx: dict) -> str:
    """NAV_TAKEOFF as the ground sends it (team._takeoff_tx)."""
    f = ground_flavour(t)
    tx = action.takeoff(t.link.sysid, f.takeoff_altitude(ALTITUDE, ctx["home_amsl"]), f.default_param)
    return result_name(t.link.command(tx.command, *tx.params))


def measure_rates(link: ProbeLink, beats: int = BEATS, timeout: float = 30.0) -> dict[str, float]:
    """Messages per autopilot heartbeat over the next ``beats`` heartbeats, by type."""
    link.heartbeat(timeout=timeout)  # start at a beat
    start = link.mark()
    n = link.wait_heartbeats(beats, timeout)
    counts = Counter(m.get_type() for m in link.since(start)
                     if not (m.get_type() == "HEARTBEAT" and m.get_srcComponent() != 1))
    return {k: c / max(n, 1) for k, c in counts.items()}


def back_on_ground(t: Target, timeout: float = 90.0) -> bool:
    """LAND if armed, then wait until disarmed (True) within ``timeout`` wall s."""
    hb = t.link.heartbeat(timeout=6.0)
    if not armed(hb):
        return True
    t.link.command(mav.MAV_CMD_NAV_LAND)
    t.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0)  # on the ground already: at once
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        hb = t.link.heartbeat(timeout=6.0)
        if hb is not None and not armed(hb):
            return True
    return False


def near_home(t: Target, lat_e7: int, lon_e7: int, tol_deg: float = 2e-5) -> bool:
    return abs(lat_e7 / 1e7 - t.home[0]) < tol_deg and abs(lon_e7 / 1e7 - t.home[1]) < tol_deg


def download(t: Target, mission_type: int, timeout: float = 5.0) -> tuple[list[Any] | None, str]:
    """Download with MISSION_REQUEST_INT; (items or None, the final note)."""
    link = t.link
    start = link.mark()
    link.mav.mission_request_list_send(link.sysid, 1, mission_type)
    cnt = link.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type, timeout, since=start)
    if cnt is None:
        ack = link.wait("MISSION_ACK", timeout=0.5, since=start)
        return None, "no MISSION_COUNT" + (f" (MISSION_ACK {mission_result(ack.type)})" if ack else "")
    items = []
    for seq in range(cnt.count):
        s = link.mark()
        link.mav.mission_request_int_send(link.sysid, 1, seq, mission_type)
        it = link.wait("MISSION_ITEM_INT", lambda m, q=seq: m.seq == q, timeout, since=s)
        if it is None:
            return None, f"no item {seq}"
        items.append(it)
    link.mav.mission_ack_send(link.sysid, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
    return items, "ok"


def mission_result(value: int) -> str:
    return enum_name("MAV_MISSION_RESULT", value, "MAV_MISSION_")


def upload(t: Target, items: list[Any], mission_type: int, timeout: float = 5.0) -> tuple[str, str, int]:
    """Upload; (the request message types used, the final MISSION_ACK type, requests seen)."""
    link = t.link
    start = link.mark()
    link.mav.mission_count_send(link.sysid, 1, len(items), mission_type)
    kinds: list[str] = []
    n = 0
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = link.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                      lambda m: m.mission_type == mission_type, max(0.0, end - time.monotonic()), since=start)
        if m is None:
            break
        start = link.mark()
        if m.get_type() == "MISSION_ACK":
            return request_kinds(kinds), mission_result(m.type), n
        kinds.append(f"{m.get_type().removeprefix('MISSION_')} {m.seq}")
        n += 1
        it = items[m.seq]
        it.target_system, it.target_component, it.seq, it.mission_type = link.sysid, 1, m.seq, mission_type
        link.mav.send(it)
    return request_kinds(kinds), NO_ANSWER, n


def request_kinds(kinds: list[str]) -> str:
    """``REQUEST 0, REQUEST_INT 1-3``: which request message asked for which items."""
    runs: list[list] = []
    for k in kinds:
        name, seq = k.rsplit(" ", 1)
        if runs and runs[-1][0] == name and runs[-1][2] == int(seq) - 1:
            runs[-1][2] = int(seq)
        else:
            runs.append([name, int(seq), int(seq)])
    return ", ".join(f"{n} {a}" if a == b else f"{n} {a}-{b}" for n, a, b in runs) or "none"


def item(t: Target, seq: int, command: int, north_m: float = 0.0, east_m: float = 0.0, alt: float = ALTITUDE,
         params: tuple[float, ...] = (), frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
         mission_type: int = MISSION) -> Any:
    lat = t.home[0] + north_m / 111_111.0
    lon = t.home[1] + east_m / (111_111.0 * math.cos(math.radians(t.home[0])))
    p = list(params) + [0.0] * (4 - len(params))
    return mav.MAVLink_mission_item_int_message(t.link.sysid, 1, seq, frame, command, 0, 1, *p,
                                                int(round(lat * 1e7)), int(round(lon * 1e7)), alt, mission_type)


def mission_items(t: Target) -> list[Any]:
    """Three waypoints, behind a home item 0 where the flavour has one (the ground's plans)."""
    wps = [(30.0, 0.0), (30.0, 30.0), (0.0, 30.0)]
    out = []
    if ground_flavour(t).item0_is_home:
        out.append(item(t, 0, mav.MAV_CMD_NAV_WAYPOINT, alt=0.0, frame=mav.MAV_FRAME_GLOBAL_INT))
    for n, e in wps:
        out.append(item(t, len(out), mav.MAV_CMD_NAV_WAYPOINT, n, e))
    return out


def heartbeat_rows(t: Target, rec: Record, hb: Any, status: bool = True) -> None:
    rec.exact("type", enum_name("MAV_TYPE", hb.type, "MAV_TYPE_"))
    rec.exact("autopilot", enum_name("MAV_AUTOPILOT", hb.autopilot, "MAV_AUTOPILOT_"))
    rec.exact("base_mode", flag_names("MAV_MODE_FLAG", hb.base_mode, "MAV_MODE_FLAG_"))
    rec.exact("custom_mode", f"{mode_text(t, hb)} ({hb.custom_mode})")
    if status:
        rec.exact("system_status", enum_name("MAV_STATE", hb.system_status, "MAV_STATE_"))
    rec.exact("mavlink_version", hb.mavlink_version)


# -- the probes, in order --------------------------------------------------------------------
@probe("boot", "the first heartbeat and an arm sent at once, before the vehicle is ready")
def boot(t: Target, rec: Record, ctx: dict) -> None:
    hb = t.link.heartbeat(timeout=60.0)
    assert hb is not None, "no heartbeat"
    rec.info("system_status at the first heartbeat", enum_name("MAV_STATE", hb.system_status, "MAV_STATE_"))
    heartbeat_rows(t, rec, hb, status=False)
    rec.info("arm at the first heartbeat", arm(t))
    disarm(t)  # in case it armed


@probe("streams", "what a vehicle streams before anything is asked, per heartbeat")
def streams(t: Target, rec: Record, ctx: dict) -> None:
    rates = measure_rates(t.link)
    unasked = [m for m in GROUND_MESSAGES if rates.get(m, 0.0) > 0]
    rec.exact("ground's messages sent unasked", " ".join(unasked) or "HEARTBEAT only")
    for m in GROUND_MESSAGES:
        rec.rough(f"{m} rate unasked", rates.get(m, 0.0))
    others = sorted(k for k in rates if k not in GROUND_MESSAGES)
    rec.info("other messages sent unasked", f"{len(others)} types" + (f" ({', '.join(others[:6])}...)"
                                                                      if len(others) > 6 else
                                                                      f" ({', '.join(others)})" if others else ""))


@probe("heartbeat", "heartbeat fields once booted, disarmed")
def heartbeat(t: Target, rec: Record, ctx: dict) -> None:
    hb = t.link.heartbeat(timeout=5.0)
    heartbeat_rows(t, rec, hb)


@probe("message interval", "SET_MESSAGE_INTERVAL for each message the ground asks for (telemetry.STREAMS), one at a time")
def message_interval(t: Target, rec: Record, ctx: dict) -> None:
    for tx in telemetry.request_streams(t.link.sysid):
        name = telemetry.message_name(int(tx.params[0]))
        rec.exact(f"{name} at {1e6 / tx.params[1]:g} Hz", result_name(t.link.command(tx.command, *tx.params)))
    rec.exact("HEARTBEAT (an interval for it)",
              result_name(t.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HEARTBEAT, 1e6)))


@probe("ready", "wait until the vehicle arms in the ground's GUIDED mode; then disarm")
def ready(t: Target, rec: Record, ctx: dict) -> None:
    refusals: list[str] = []
    end = time.monotonic() + 90.0
    result = NO_ANSWER
    while time.monotonic() < end:
        res, _mode = set_mode(t, "GUIDED")
        if res == "ACCEPTED":
            result = arm(t)
            if result == "ACCEPTED":
                break
            refusals.append(f"arm {result}")
        else:
            refusals.append(f"GUIDED {res}")
        t.link.wait_heartbeats(2, 5.0)
    rec.info("refusals while not ready", ", ".join(sorted(set(refusals))) or "none")
    rec.exact("arm when ready", result)
    rec.exact("heartbeat after arming", armed_after(t, True))
    rec.exact("disarm on the ground", disarm(t))
    rec.exact("heartbeat after disarming", armed_after(t, False))
    rec.exact("disarm when disarmed", disarm(t))


@probe("home", "REQUEST_MESSAGE HOME_POSITION and AUTOPILOT_VERSION, and HOME_POSITION's fields")
def home(t: Target, rec: Record, ctx: dict) -> None:
    link = t.link
    start = link.mark()
    rec.exact("REQUEST_MESSAGE HOME_POSITION", result_name(
        link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)))
    hp = link.wait("HOME_POSITION", timeout=6.0, since=start)
    rec.exact("HOME_POSITION sent", "yes" if hp else "no")
    if hp is not None:
        ctx["home_amsl"] = hp.altitude / 1000.0
        rec.exact("HOME_POSITION at the start position", "yes" if near_home(t, hp.latitude, hp.longitude) else "no")
        # within 3 m: real PX4's barometric height wanders 1-2 m from SIH's truth
        rec.exact("HOME_POSITION altitude within 3 m of the start's", "yes" if abs(hp.altitude / 1000 - t.home[2]) < 3 else "no")
        rec.exact("HOME_POSITION local x, y, z within 3 m of 0",
                  "yes" if max(abs(hp.x), abs(hp.y), abs(hp.z)) < 3.0 else f"no ({hp.x:.1f}, {hp.y:.1f}, {hp.z:.1f})")
    start = link.mark()
    rec.exact("REQUEST_MESSAGE AUTOPILOT_VERSION", result_name(
        link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)))
    av = link.wait("AUTOPILOT_VERSION", timeout=6.0, since=start)
    rec.exact("AUTOPILOT_VERSION sent", "yes" if av else "no")
    if av is not None:
        caps = [c for c in CAPABILITIES if av.capabilities & getattr(mav, f"MAV_PROTOCOL_CAPABILITY_{c}")]
        rec.exact("capabilities (of those the clients read)", " ".join(caps))
        v = av.flight_sw_version
        rec.info("flight_sw_version", f"{v >> 24}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}")
    rec.exact("MAV_CMD_GET_HOME_POSITION", result_name(link.command(mav.MAV_CMD_GET_HOME_POSITION)))
    rec.exact("unknown command (31999)", result_name(link.command(UNKNOWN_COMMAND)))


@probe("rates", "the rates of the messages the ground asked for, once the vehicle is ready")
def rates(t: Target, rec: Record, ctx: dict) -> None:
    got = measure_rates(t.link)
    for msg_id, hz in telemetry.STREAMS.items():
        name = telemetry.message_name(msg_id)
        rec.rough(f"{name} after asking {hz:g} Hz", got.get(name, 0.0))


@probe("empty plans", "download of each plan type before anything was uploaded")
def empty_plans(t: Target, rec: Record, ctx: dict) -> None:
    for mtype, name in ((MISSION, "mission"), (FENCE, "fence"), (RALLY, "rally")):
        items, note = download(t, mtype)
        if items is None:
            rec.exact(f"empty {name} download", note)
            continue
        text = f"{len(items)} item(s)"
        if items:
            i0 = items[0]
            text += (f"; item 0 {enum_name('MAV_CMD', i0.command, 'MAV_CMD_')}"
                     f" {'at home' if near_home(t, i0.x, i0.y) else 'elsewhere'}")
        rec.exact(f"empty {name} download", text)
    cur = t.link.wait("MISSION_CURRENT", timeout=6.0)
    rec.info("MISSION_CURRENT with no mission", "not sent" if cur is None else f"seq {cur.seq}")


@probe("mission", "upload and download of a 3-waypoint mission (home as item 0 on ArduPilot)")
def mission(t: Target, rec: Record, ctx: dict) -> None:
    items = mission_items(t)
    kinds, ack, n = upload(t, items, MISSION)
    rec.exact("upload: the vehicle requests with", kinds)
    rec.exact("upload: requests for all items", "yes" if n == len(items) else f"{n} of {len(items)}")
    rec.exact("upload: final MISSION_ACK", ack)
    got, note = download(t, MISSION)
    if got is None:
        rec.exact("download", note)
        return
    rec.exact("download: items", len(got))
    rec.exact("download: item 0", f"{enum_name('MAV_CMD', got[0].command, 'MAV_CMD_')}"
                                  f" {'at home' if near_home(t, got[0].x, got[0].y) else 'at the first waypoint'}")
    rec.exact("download: frames", " ".join(sorted({enum_name("MAV_FRAME", i.frame, "MAV_FRAME_") for i in got})))
    rec.exact("download: equal to the upload (seq >= 1)",
              "yes" if all((a.command, a.x, a.y, a.z) == (b.command, b.x, b.y, b.z)
                           for a, b in zip(items[1:], got[1:])) else "no")
    cur = t.link.wait("MISSION_CURRENT", timeout=6.0)
    rec.exact("MISSION_CURRENT after the upload", NO_ANSWER if cur is None else f"seq {cur.seq}")


@probe("modes on the ground", "DO_SET_MODE to each of the ground's modes, disarmed, read back from the heartbeat")
def modes_on_ground(t: Target, rec: Record, ctx: dict) -> None:
    for mode in ("GUIDED", "AUTO", "RTL", "LAND", "TAKEOFF", "LOITER"):
        res, back = set_mode(t, mode)
        want = custom_mode_of(t, mode)
        hb = t.link.heartbeat(timeout=6.0)
        flags = "-" if hb is None else flag_names("MAV_MODE_FLAG", hb.base_mode, "MAV_MODE_FLAG_")
        rec.exact(f"{mode}", f"{res}; heartbeat {back}" + ("" if want is None else f" (asked {want})")
                  + f", base_mode {flags}")
    set_mode(t, "GUIDED")


@probe("plans", "fence (4-vertex inclusion polygon) and rally (1 point) upload, download, clear")
def plans(t: Target, rec: Record, ctx: dict) -> None:
    fence = [item(t, i, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, n, e, 0.0, (4.0,), mav.MAV_FRAME_GLOBAL_INT,
                  FENCE) for i, (n, e) in enumerate(((-200, -200), (-200, 200), (200, 200), (200, -200)))]
    rally = [item(t, 0, mav.MAV_CMD_NAV_RALLY_POINT, 20.0, 20.0, ALTITUDE, mission_type=RALLY)]
    for name, mtype, items in (("fence", FENCE, fence), ("rally", RALLY, rally)):
        kinds, ack, _ = upload(t, items, mtype)
        rec.exact(f"{name} upload", f"requests {kinds}; {ack}")
        got, note = download(t, mtype)
        rec.exact(f"{name} download", note if got is None else f"{len(got)} item(s)")
        start = t.link.mark()
        t.link.mav.mission_clear_all_send(t.link.sysid, 1, mtype)
        a = t.link.wait("MISSION_ACK", lambda m: m.mission_type == mtype, 3.0, since=start)
        rec.exact(f"{name} clear", NO_ANSWER if a is None else mission_result(a.type))


@probe("takeoff refused", "NAV_TAKEOFF disarmed, and armed in a mode the ground does not take off in")
def takeoff_refused(t: Target, rec: Record, ctx: dict) -> None:
    set_mode(t, "GUIDED")
    rec.exact("disarmed", takeoff(t, ctx))
    rec.exact("mode after a takeoff disarmed", mode_text(t, t.link.settled_heartbeat(lambda h: False, 1.0)))
    wrong = "STABILIZE" if t.flavour == "ardupilot" else "POSCTL"
    res, back = set_mode(t, wrong)
    rec.exact(f"DO_SET_MODE {wrong}", f"{res}; heartbeat {back}")
    rec.exact(f"arm in {wrong}", arm(t))
    rec.exact(f"takeoff in {wrong}", takeoff(t, ctx))
    rec.exact("back on the ground, disarmed", "yes" if back_on_ground(t) else "no")
    set_mode(t, "GUIDED")


@probe("flight", "GUIDED, arm, take off, DO_CHANGE_SPEED, DO_REPOSITION (COMMAND_INT) as the ground sends them")
def flight(t: Target, rec: Record, ctx: dict) -> None:
    link, f = t.link, ground_flavour(t)
    set_mode(t, "GUIDED")
    rec.exact("arm", arm(t))
    rec.exact("takeoff", takeoff(t, ctx))
    hb = link.heartbeat(timeout=6.0)
    rec.exact("mode just after the takeoff", mode_text(t, hb))
    up = link.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt >= (ALTITUDE - 1.5) * 1000, timeout=60.0)
    rec.exact(f"reaches {ALTITUDE:g} m", "yes" if up else "no")
    if up is None:
        return
    hb = link.settled_heartbeat(lambda h: h.custom_mode == custom_mode_of(t, "GUIDED"), timeout=5.0)
    rec.exact("mode at altitude", mode_text(t, hb))
    ess = link.wait("EXTENDED_SYS_STATE", timeout=5.0)
    rec.info("landed_state on the way up", NO_ANSWER if ess is None else
             enum_name("MAV_LANDED_STATE", ess.landed_state, "MAV_LANDED_STATE_"))
    ess = link.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == mav.MAV_LANDED_STATE_IN_AIR, timeout=20.0)
    rec.exact("landed_state IN_AIR once the takeoff is done", "yes" if ess else "no")
    tx = action.change_speed(link.sysid, 5.0)
    rec.exact("DO_CHANGE_SPEED 5 m/s", result_name(link.command(tx.command, *tx.params)))
    lat, lon = t.home[0] + 30.0 / 111_111.0, t.home[1]
    frame, z = f.goto_altitude(ALTITUDE, ctx["home_amsl"])
    tx = action.reposition(link.sysid, lat, lon, z, frame=frame)
    ack = link.command_int(tx.command, frame, tuple(tx.params[:4]), lat, lon, z)
    rec.exact(f"DO_REPOSITION 30 m north ({enum_name('MAV_FRAME', frame, 'MAV_FRAME_')})", result_name(ack))
    hb = link.heartbeat(timeout=6.0)
    rec.exact("mode after DO_REPOSITION", mode_text(t, hb))
    there = link.wait("GLOBAL_POSITION_INT", lambda m: m.lat >= (lat - 5.0 / 111_111.0) * 1e7, timeout=60.0)
    rec.exact("flies there", "yes" if there else "no")
    if there is not None:
        # within 5 m: real PX4's estimate of its height wanders 1-2 m from SIH's truth; what
        # is compared is the frame it read (AMSL read as relative lands it, or flies 488 m up)
        rec.exact(f"at {ALTITUDE:g} m there (within 5 m)", "yes" if abs(there.relative_alt / 1000 - ALTITUDE) < 5.0
                  else f"no ({there.relative_alt / 1000:.1f} m)")


@probe("mission flight", "MISSION_START in the air, MISSION_CURRENT, then RTL and LAND")
def mission_flight(t: Target, rec: Record, ctx: dict) -> None:
    link = t.link
    if not armed(link.heartbeat(timeout=6.0)):
        rec.exact("airborne", "no")
        return
    tx = action.mission_start(link.sysid)
    rec.exact("MISSION_START", result_name(link.command(tx.command, *tx.params)))
    hb = link.settled_heartbeat(lambda h: h.custom_mode == custom_mode_of(t, "AUTO"), timeout=6.0)
    rec.exact("mode after MISSION_START", mode_text(t, hb))
    first = 1 if ground_flavour(t).item0_is_home else 0
    cur = link.wait("MISSION_CURRENT", lambda m: m.seq > first, timeout=60.0)
    rec.exact("MISSION_CURRENT moves past the first waypoint", "yes" if cur else "no")
    tx = action.return_to_launch(link.sysid)
    rec.exact("NAV_RETURN_TO_LAUNCH", result_name(link.command(tx.command)))
    hb = link.settled_heartbeat(lambda h: h.custom_mode == custom_mode_of(t, "RTL"), timeout=6.0)
    rec.exact("mode after RTL", mode_text(t, hb))
    tx = action.land(link.sysid)
    rec.exact("NAV_LAND", result_name(link.command(tx.command)))
    hb = link.settled_heartbeat(lambda h: h.custom_mode == custom_mode_of(t, "LAND"), timeout=6.0)
    rec.exact("mode after LAND", mode_text(t, hb))
    end = time.monotonic() + 90.0
    while time.monotonic() < end and armed(link.heartbeat(timeout=6.0)):
        pass
    hb = link.heartbeat(timeout=6.0)
    rec.exact("disarms itself after landing", "no" if armed(hb) else "yes")
    rec.exact("mode once landed", mode_text(t, hb))
    rec.exact("NAV_RETURN_TO_LAUNCH on the ground", result_name(link.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)))
    rec.exact("NAV_LAND on the ground", result_name(link.command(mav.MAV_CMD_NAV_LAND)))


@probe("termination", "DO_FLIGHTTERMINATION on the ground, disarmed, then in the air (how the world shoots a vehicle down)")
def termination(t: Target, rec: Record, ctx: dict) -> None:
    link = t.link
    tx = action.terminate(link.sysid)
    rec.exact("on the ground", result_name(link.command(tx.command, *tx.params)))
    hb = link.heartbeat(timeout=6.0)
    rec.exact("heartbeat after, on the ground", NO_ANSWER if hb is None else
              f"{enum_name('MAV_STATE', hb.system_status, 'MAV_STATE_')}, {'armed' if armed(hb) else 'disarmed'}")
    set_mode(t, "GUIDED")
    if arm(t) != "ACCEPTED" or takeoff(t, ctx) != "ACCEPTED":
        rec.exact("in the air", "could not take off again")
        return
    up = link.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt >= 5000, timeout=60.0)
    if up is None:
        rec.exact("in the air", "did not climb to 5 m")
        return
    rec.exact("in the air", result_name(link.command(tx.command, *tx.params)))
    hb = link.heartbeat(timeout=6.0)
    rec.exact("heartbeat after, in the air", NO_ANSWER if hb is None else
              f"{enum_name('MAV_STATE', hb.system_status, 'MAV_STATE_')}, {'armed' if armed(hb) else 'disarmed'}")
    down = link.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt < 1000, timeout=30.0)
    rec.exact("falls", "yes" if down else "no")


@probe("nan", "SET_MESSAGE_INTERVAL with NaN in param3 (MAVSDK's 'unused'), last: real ArduPilot SITL aborts on it")
def nan_param(t: Target, rec: Record, ctx: dict) -> None:
    ack = t.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SYS_STATUS, 1e6, math.nan, timeout=6.0)
    rec.exact("SET_MESSAGE_INTERVAL param3 NaN", result_name(ack))
    gone = t.link.wait_for(lambda: not t.alive(), timeout=6.0)
    beats = 0 if gone else t.link.wait_heartbeats(2, 5.0)
    rec.exact("the vehicle afterwards", "process exited" if gone else
              ("keeps running" if beats == 2 else "stopped beating"))
