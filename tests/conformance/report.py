"""Fake vs real, row by row: the verdicts, the known differences and their reasons, and
docs/conformance.md (written from one run, read back by the staleness checks).

A row differs *known* when :data:`KNOWN` gives it a reason (why the fake cannot or need not
match); any other difference fails the suite. Rows are matched by ``fnmatch`` patterns.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass
from pathlib import Path

from .probes import PROBES, RATE_FACTOR, Record

DOC = Path(__file__).resolve().parents[2] / "docs" / "conformance.md"
SAME, WITHIN, KNOWN_DIFF, DIFFERS, INFO = "same", f"same (within x{RATE_FACTOR:g})", "differs (known)", \
    "DIFFERS", "info"

_RATES_PX4 = ("The offboard link of PX4 SITL (UDP 14540, PX4's onboard mode) streams 5 to 100 times the "
              "fake's rates, and its rate per heartbeat changes from run to run (46 and 94 GLOBAL_POSITION_INT "
              "per heartbeat in two runs of this suite). The fake sends about PX4's normal-link rates: enough "
              "for every client, cheap for 20 simulated vehicles at 100x, and the ground asks for what it "
              "needs anyway (telemetry.STREAMS).")
_REQUEST_KIND = ("Every client here (the ground, MAVSDK, MAVProxy, fake_autopilot.testing.upload) answers "
                 "either request with MISSION_ITEM_INT, so the ground does not depend on it. The fake asks "
                 "with MISSION_REQUEST_INT always; making it ask as real firmware does (ArduPilot: "
                 "MISSION_REQUEST always; PX4: MISSION_REQUEST until the ground has spoken MISSION_ITEM_INT "
                 "or MISSION_REQUEST_INT, its _int_mode) changes what some 50 tests of the fake's mission "
                 "protocol and fault injection assert, and is left to a change of its own.")

KNOWN: dict[str, dict[str, str]] = {
    "px4": {
        "streams: * rate unasked": _RATES_PX4,
        "streams: other messages sent unasked": "PX4 streams many messages nobody here reads; the fake "
                                                "sends only what the clients use.",
        "boot: system_status at the first heartbeat": "PX4 SITL's first heartbeats come while it initialises "
                                                      "(UNINIT); the fake is up at once.",
        "boot: arm at the first heartbeat": "The fake PX4 is ready to arm at once (arm_settle_s 0 by default, "
                                            "so that tests fly without waiting); PX4 SITL needs a few seconds "
                                            "for its estimator. The ground retries arming (control.team.ArmTx).",
        "home: flight_sw_version": "The fake reports 1.15.4; nothing reads the version.",
        "mission: upload: the vehicle requests with": _REQUEST_KIND,
        "mission flight: mode once landed": "After landing and disarming, PX4 SITL reports AUTO.MISSION (the "
                                            "mission it was flying before RTL), the fake stays in AUTO.LAND. "
                                            "The cause inside PX4 is not identified; the ground reads no mode "
                                            "after a landing.",
        "termination: heartbeat after, on the ground": "PX4 SITL reports MAV_STATE_UNINIT after refusing the "
                                                       "termination of a landed vehicle; the fake STANDBY. The "
                                                       "ground reads only MAV_STATE_FLIGHT_TERMINATION.",
    },
    "ardupilot": {
        "boot: base_mode": "ArduCopter's first heartbeat, while it initialises, has GUIDED_ENABLED (its "
                           "position controller counts as active); the fake's first heartbeat is already "
                           "the initialised one. No client reads that flag.",
        "boot: system_status at the first heartbeat": "ArduCopter SITL's first heartbeats say MAV_STATE_BOOT; "
                                                      "the fake is up at once.",
        "streams: other messages sent unasked": "ArduCopter sends its boot STATUSTEXTs and some PARAM_VALUEs "
                                                "unasked; the fake sends none.",
        "ready: refusals while not ready": "Timing: ArduCopter needs 10-20 s of simulated time for its EKF, "
                                           "the fake 5 s (arm_settle_s); this probe starts after the fake's.",
        "home: flight_sw_version": "The fake reports 4.5.7; nothing reads the version.",
        "mission: upload: the vehicle requests with": _REQUEST_KIND,
        "plans: fence upload": _REQUEST_KIND,
        "plans: rally upload": _REQUEST_KIND,
        "mission: MISSION_CURRENT after the upload": "ArduCopter reports seq 0 (no current command) until the "
                                                     "mission starts; the fake its first item (1). The ground "
                                                     "reads MISSION_CURRENT only once the mission runs; tests "
                                                     "of the fake's mission service assert seq 1, so the change "
                                                     "is left to a change of its own.",
        "flight: landed_state on the way up": "ArduCopter says TAKEOFF until its takeoff is complete at the "
                                              "target altitude; the fake ends its takeoff 0.3 m below. Both say "
                                              "IN_AIR once it is done (the exact row below).",
        "termination: heartbeat after, in the air": "ArduCopter only disarms (MAV_STATE_STANDBY) and falls. The "
                                                    "fake says MAV_STATE_FLIGHT_TERMINATION, which the ground "
                                                    "takes as a vehicle's last word (mission_ctrl/link/"
                                                    "liveness.py): the simulated world's shoot-downs rely on it. "
                                                    "Against real ArduCopter the ground learns the loss from "
                                                    "the silence after the crash instead.",
        "nan: *": "Real ArduCopter SITL aborts on the floating-point exception of a NaN it converts (here "
                  "SET_MESSAGE_INTERVAL's param3); the fake must not crash, it ignores the parameter. The "
                  "ground sends 0 for ArduPilot's unused parameters (Flavour.default_param).",
    },
}


# reasons for rows that depend on timing (how soon a SITL is ready): a run may see no difference
TIMING = frozenset({"boot: arm at the first heartbeat", "boot: system_status at the first heartbeat",
                    "ready: refusals while not ready", "flight: landed_state on the way up"})


@dataclass(frozen=True)
class Row:
    aspect: str
    kind: str  # exact | rough | info
    fake: str
    real: str
    verdict: str
    reason: str = ""


def known_reason(flavour: str, aspect: str) -> str:
    for pattern, reason in KNOWN.get(flavour, {}).items():
        if fnmatch.fnmatchcase(aspect, pattern):
            return reason
    return ""


def _rate(hz: float | None) -> str:
    return "-" if hz is None else ("0" if hz == 0 else f"{hz:.2g}/beat")


def _rates_agree(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a == b
    if a == 0 or b == 0:
        return a == b
    return max(a, b) / min(a, b) <= RATE_FACTOR


def compare(flavour: str, fake: Record, real: Record) -> list[Row]:
    """Every row either side has, in probe order, with its verdict."""
    rows: list[Row] = []
    order = list(dict.fromkeys(fake.rows() + real.rows()))
    order.sort(key=lambda a: next((i for i, p in enumerate(PROBES) if a.startswith(p.name + ": ")), len(PROBES)))
    for a in order:
        reason = known_reason(flavour, a)
        if a in fake.rough_rows or a in real.rough_rows:
            f, r = fake.rough_rows.get(a), real.rough_rows.get(a)
            ok = _rates_agree(f, r)
            rows.append(Row(a, "rough", _rate(f), _rate(r), WITHIN if ok else (KNOWN_DIFF if reason else DIFFERS),
                            "" if ok else reason))
        elif a in fake.info_rows or a in real.info_rows:
            f, r = fake.info_rows.get(a, "-"), real.info_rows.get(a, "-")
            rows.append(Row(a, "info", f, r, SAME if f == r else INFO, "" if f == r else reason))
        else:
            f, r = fake.exact_rows.get(a, "-"), real.exact_rows.get(a, "-")
            ok = f == r
            rows.append(Row(a, "exact", f, r, SAME if ok else (KNOWN_DIFF if reason else DIFFERS), "" if ok else reason))
    return rows


def _cell(text: str) -> str:
    return text.replace("|", "/").replace("\n", " ")


HEADER = "| aspect | fake | real | verdict |"


def render(results: dict[str, list[Row]], durations: dict[str, dict[str, float]]) -> str:
    """docs/conformance.md from the rows of each flavour (and the probes' wall times)."""
    names = {"px4": "fake px4 vs PX4 SITL", "ardupilot": "fake ardupilot vs ArduCopter SITL"}
    out = ["# Conformance: the fake autopilot against real PX4 and ArduCopter SITL", "",
           "Written by `python -m tests.conformance --write` (or `COOPSEARCH_WRITE_CONFORMANCE=1 pytest "
           "tests/test_conformance.py`) from one run of the probes in `tests/conformance/probes.py`: the same "
           "scripted MAVLink exchanges against the fake autopilot and against the matching real SITL (PX4 "
           "main 752ecd3d, 1.17.0 dev, SIH quadrotor; ArduCopter 4.7.0-dev), both at speedup 5. "
           "`tests/test_conformance.py` fails on any difference not listed below, and on a table that no "
           "longer says what the suite observes (the *exact* rows; rates and timings are not checked).", "",
           "Kinds: *exact* rows must be equal; *rough* rows are rates in messages per heartbeat (1 Hz of "
           f"simulated time on every stack) and agree within a factor of {RATE_FACTOR:g}; *info* rows are "
           "shown, not compared. Values: MAV_RESULT and enum names without their prefixes; modes as the "
           "ground names them (mission_ctrl/link/flavours.py), with the custom_mode number.", ""]
    for flavour, rows in results.items():
        out += [f"## {names.get(flavour, flavour)}", "", HEADER, "|---|---|---|---|"]
        out += [f"| {_cell(r.aspect)} | {_cell(r.fake)} | {_cell(r.real)} | {r.verdict} |" for r in rows]
        out += ["", "### Remaining differences", ""]
        diffs = [r for r in rows if r.verdict in (KNOWN_DIFF, DIFFERS, INFO)]
        seen: dict[str, list[str]] = {}
        for r in diffs:
            seen.setdefault(r.reason or "No reason recorded: a difference to fix.", []).append(r.aspect)
        out += [f"- **{', '.join(a)}**: {reason}" for reason, a in seen.items()] or ["None."]
        d = durations.get(flavour, {})
        if d:
            real = d.get("real", {})
            out += ["", f"Wall times of this run: the fake's probes {sum(d.get('fake', {}).values()):.0f} s; "
                        f"the real SITL {real.get('(total)', 0):.0f} s from start to the last probe, "
                        f"{real.get('(boot)', 0):.0f} s of it until its first heartbeat."]
        out.append("")
    return "\n".join(out)


def parse(text: str) -> dict[str, dict[str, tuple[str, str, str]]]:
    """{flavour: {aspect: (fake, real, verdict)}} from a rendered document."""
    out: dict[str, dict[str, tuple[str, str, str]]] = {}
    flavour = None
    for line in text.splitlines():
        m = re.match(r"## fake (\w+) vs ", line)
        if m:
            flavour = m.group(1)
            out[flavour] = {}
            continue
        if flavour and line.startswith("| ") and line != HEADER:
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            if len(cells) == 4:
                out[flavour][cells[0]] = (cells[1], cells[2], cells[3])
    return out


def stale_rows(doc: dict[str, dict[str, tuple[str, str, str]]], flavour: str, rows: list[Row],
               sides: tuple[str, ...] = ("fake", "real")) -> list[str]:
    """The exact rows whose observed values (of ``sides``) the document does not say."""
    table = doc.get(flavour, {})
    bad = []
    for r in rows:
        if r.kind != "exact":
            continue
        got = table.get(_cell(r.aspect))
        if got is None:
            bad.append(f"{r.aspect}: not in the document")
            continue
        for side, value, written in (("fake", r.fake, got[0]), ("real", r.real, got[1])):
            if side in sides and _cell(value) != written:
                bad.append(f"{r.aspect} ({side}): observed {value!r}, the document says {written!r}")
    return bad
