"""The closed loop over MAVLink: equal to the direct run, robust to loss and silence."""

import csv
import json
import os
import socket
import threading
import time

import pytest

from sim_bridge import scenario as sc
from sim_bridge.runs import LoopOptions, run_mavlink
from sim_bridge.runs import run_direct


def rows(path):
    with open(path) as f:
        return list(csv.reader(f))


def fly(tmp_path, name, s, strategy, seed, **opts):
    out = tmp_path / name
    summary = run_mavlink(s, strategy, seed, out, LoopOptions(**opts))
    return summary, rows(out / "run.csv")


def direct(tmp_path, s, strategy, seed, summary=False):
    out = tmp_path / f"direct-{strategy}-{seed}"
    doc = run_direct(s, strategy, seed, out)
    return (rows(out / "run.csv"), doc) if summary else rows(out / "run.csv")


@pytest.mark.parametrize("strategy", ["cooperative", "greedy", "random", "coordinated"])
@pytest.mark.parametrize("seed", [1, 7])
def test_lockstep_mavlink_run_equals_the_direct_run(tmp_path, strategy, seed):
    """The same rows, and the same record of every vehicle in the one summary schema:
    its cells, whether and why and at which row it was lost."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=15", "pkill=0.5"])  # deaths early
    summary, got = fly(tmp_path, "ml", s, strategy, seed)
    assert summary["error"] is None
    want, doc = direct(tmp_path, s, strategy, seed, summary=True)
    assert got == want
    assert summary["vehicles"] == doc["vehicles"]
    assert any(not v["alive"] for v in doc["vehicles"])


def test_px4_flavour_gives_the_same_run(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=12"])
    summary, got = fly(tmp_path, "px4", s, "cooperative", 3, autopilot="px4")
    assert summary["error"] is None
    assert got == direct(tmp_path, s, "cooperative", 3)


@pytest.mark.slow
def test_full_250_step_lockstep_run_equals_the_direct_run(tmp_path):
    s = sc.preset("paper")
    summary, got = fly(tmp_path, "full", s, "cooperative", 0)
    assert len(got) == 252
    assert got == direct(tmp_path, s, "cooperative", 0)
    assert summary["late_decisions"] == 0


@pytest.mark.timeout(120)
def test_a_hundred_vehicles_over_a_100x100_grid_in_lockstep_equal_the_direct_run(tmp_path):
    """Fleet scale in one process: 100 fake autopilots, each on its own loopback port."""
    s = sc.apply_sets(sc.preset("paper"), ["N=100", "Lx=100", "Ly=100", "targets=500", "M=125",
                                           "T_f=4", "pkill=0.5"])  # deaths at once
    summary, got = fly(tmp_path, "fleet", s, "cooperative", 3, wait_timeout=20.0,
                       step_timeout=20.0)
    assert summary["error"] is None and summary["world"]["left_behind"] == []
    assert [int(r[0]) for r in got[1:]] == list(range(5))
    assert got == direct(tmp_path, s, "cooperative", 3)
    assert summary["world"]["kills"], "pkill 0.5 over 125 threats should shoot someone down"
    assert sum(v["alive"] for v in summary["vehicles"]) == int(got[-1][5])
    # the ground hears what it needs, not a flood: about 120 messages per vehicle in all
    # here (setup included), where telemetry and heartbeats at the lockstep clock's pace
    # made more than 500
    assert summary["link"]["received"] < 100 * 300


@pytest.mark.slow
def test_twenty_percent_loss_and_latency_change_nothing(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=25", "pkill=0.4"])
    summary, got = fly(tmp_path, "lossy", s, "cooperative", 5, loss=0.2, latency_ms=15)
    assert got == direct(tmp_path, s, "cooperative", 5)
    assert summary["world"]["kills"], "the scenario should see deaths"
    lost = [v for v in summary["vehicles"] if not v["alive"]]
    assert len(lost) == 5 - int(got[-1][5])


def test_a_vehicle_that_falls_silent_is_lost_and_the_others_carry_on(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=20", "M=0"])  # no threats: only the silence
    summary, got = fly(tmp_path, "silent", s, "cooperative", 2, silence={2: 45.0})
    assert summary["error"] is None
    assert int(got[-1][0]) == 20  # all steps flown
    v = summary["vehicles"][2]
    assert not v["alive"] and "silent" in (v["lost"] or "")
    assert [x["alive"] for i, x in enumerate(summary["vehicles"]) if i != 2] == [True] * 4
    assert int(got[-1][5]) == 4


def test_garbage_and_strangers_on_the_ground_port_are_counted_not_fatal(tmp_path):
    from coopsearch_dialect import mavlink

    s = sc.apply_sets(sc.preset("paper"), ["T_f=12"])
    stop = threading.Event()

    def pest(ports):
        def run():
            sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            enc = mavlink.MAVLink(None, srcSystem=200, srcComponent=1)
            hb = mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(enc)
            deadline = time.monotonic() + 60
            while not stop.is_set() and time.monotonic() < deadline:
                for p in ports:
                    sk.sendto(b"\xfd\x09garbage\x00\xff" * 3, ("127.0.0.1", p))
                    sk.sendto(hb, ("127.0.0.1", p))
                time.sleep(0.02)
            sk.close()
        threading.Thread(target=run, daemon=True).start()

    try:
        summary, got = fly(tmp_path, "pest", s, "cooperative", 4, on_ports=pest)
    finally:
        stop.set()
    assert got == direct(tmp_path, s, "cooperative", 4)
    assert summary["link"]["bad_data"] > 0 and summary["link"]["unknown_system"] > 0


def test_free_running_flies_every_step_without_late_decisions(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=15", "M=0"])
    summary, got = fly(tmp_path, "free", s, "cooperative", 1, lockstep=False, speedup=40)
    assert summary["error"] is None and summary["clock"] == "free-running x40"
    assert [int(r[0]) for r in got[1:]] == list(range(16))
    assert summary["world"]["scans"] >= 5 * 15
    assert summary["late_decisions"] == 0
    assert float(got[-1][4]) < 1.0


def test_cli_run_over_mavlink_and_its_bad_input(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "cli"
    r = subprocess.run(
        [sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink", "--steps", "8",
         "--seed", "2", "--out", str(out), "-q"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert (out / "vehicle-5.plan").exists() and (out / "summary.json").exists()
    for bad in (["--loss", "1.5"], ["--speedup", "0"], ["--set", "cell_size=0"],
                ["--set", "lat0=95"], ["--latency-ms", "-3"]):
        r = subprocess.run(
            [sys.executable, "-m", "sim_bridge.cli", "run", "--transport", "mavlink", *bad,
             "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=60,
        )
        assert r.returncode == 2 and "Traceback" not in r.stderr, (bad, r.stderr)


def test_a_ground_station_on_the_gcs_port_sees_and_commands_every_vehicle(tmp_path):
    from coopsearch_dialect import mavlink

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.1)
    port = gcs.getsockname()[1]
    seen: set[int] = set()
    answered: set[int] = set()
    stop = threading.Event()

    def station():
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        enc = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
        asked = False
        deadline = time.monotonic() + 60
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                data, addr = gcs.recvfrom(65535)
            except socket.timeout:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    seen.add(m.get_srcSystem())
                if m.get_type() == "AUTOPILOT_VERSION":
                    answered.add(m.get_srcSystem())
            if len(seen) == 5 and not asked:
                req = mavlink.MAVLink_command_long_message(
                    3, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
                gcs.sendto(req.pack(enc), addr)
                asked = True

    th = threading.Thread(target=station, daemon=True)
    th.start()
    s = sc.apply_sets(sc.preset("paper"), ["T_f=10"])
    try:
        summary, got = fly(tmp_path, "gcs", s, "cooperative", 1, gcs=f"udpout:127.0.0.1:{port}")
    finally:
        stop.set()
        th.join(5)
        gcs.close()
    assert seen == {1, 2, 3, 4, 5}
    assert answered == {3}
    assert got == direct(tmp_path, s, "cooperative", 1)  # watching changes nothing


def _consecutive_free_ports(n):
    for base in range(21000 + (int(time.time() * 1000) % 2000) * 17, 60000, 7):
        socks = []
        try:
            for i in range(n):
                sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sk)
                sk.bind(("127.0.0.1", base + i))
            return base
        except OSError:
            continue
        finally:
            for sk in socks:
                sk.close()
    raise RuntimeError("no free ports")


@pytest.mark.parametrize("keyed, radio", [(False, []), (True, []),
                                           (False, ["comm_range=6", "comm_loss=0.2"])],
                         ids=["unsigned", "signed", "networked"])
def test_external_autopilots_are_flown_scanned_and_shot_down(tmp_path, keyed, radio):
    """Three fake-autopilot processes as the external vehicles (--connect); signed: the
    vehicles and the ground share a key, and the bridge signs the scans it makes;
    networked: each vehicle's own planner, fed by a radio played from where they report."""
    import signal
    import subprocess

    base = _consecutive_free_ports(3)
    key_args, key = [], None
    if keyed:
        key = bytes(range(32))
        (tmp_path / "key").write_text(key.hex())
        key_args = ["--signing-key", str(tmp_path / "key")]
    proc = subprocess.Popen(
        ["fake-autopilot", "--sysid", "11", "--autopilot", "ardupilot", "--count", "3",
         "--connect", f"udpout:127.0.0.1:{base}", "--speedup", "20", "--quiet",
         "--home", "47.397742,8.545594,488", *key_args],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        s = sc.apply_sets(sc.preset("paper"), ["T_f=20", "pkill=0.6", "M=10", *radio])
        summary, got = fly(tmp_path, "ext", s, "cooperative", 0, step_timeout=20.0,
                           connect=tuple(f"udpin:127.0.0.1:{base + i}" for i in range(3)),
                           signing_key=key)
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(10)
    assert summary["error"] is None and summary["clock"] == "external"
    assert summary["link"]["unsigned"] == summary["link"]["bad_signature"] == 0
    assert [v["sysid"] for v in summary["vehicles"]] == [11, 12, 13]
    assert int(got[-1][0]) == 20
    killed = {i for k, i, _ in summary["world"]["kills"] if k < 20}  # the last may be late
    assert killed, "pkill 0.6 over ten threats should shoot someone down"
    everyone = {i for _, i, _ in summary["world"]["kills"]}
    for i, v in enumerate(summary["vehicles"]):
        if i in killed:
            assert v["lost"] == "flight termination"
        if i not in everyone:
            assert v["lost"] is None
    assert summary["world"]["scans"] >= 20
    if radio:
        assert got[0][-1] == "messages_delivered"
        net = [v["network"] for v in summary["vehicles"]]
        assert sum(v["received"] for v in net) == sum(int(r[-1]) for r in got[1:]) > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_lockstep_equals_direct_under_half_the_packets_lost_each_way_with_deaths(tmp_path, seed):
    """50% loss each way, pkill 0.6: the world and the ground agree on every death."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=25", "pkill=0.6"])
    summary, got = fly(tmp_path, "lossy", s, "cooperative", seed, loss=0.5)
    assert summary["error"] is None
    assert got == direct(tmp_path, s, "cooperative", seed)
    assert summary["world"]["left_behind"] == []
    dead = [v for v in summary["vehicles"] if not v["alive"]]
    assert len(dead) == len(summary["world"]["kills"])  # lost on both sides, and only those
    assert all(v["lost"] in ("flight termination", "silent for 6 s") for v in dead)


def test_lockstep_equals_direct_through_a_3_s_outage_of_one_vehicle(tmp_path):
    """An outage longer than the heartbeat timeout: the ground calls the vehicle silent,
    the world's clock runs on while it waits, the link comes back, nothing is lost."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=25", "M=0"])
    summary, got = fly(tmp_path, "outage", s, "cooperative", 4, outages={1: ((50.0, 53.0),)})
    assert summary["error"] is None
    assert got == direct(tmp_path, s, "cooperative", 4)
    assert all(v["alive"] for v in summary["vehicles"])


def test_lockstep_equals_direct_through_a_5_s_outage_of_every_vehicle(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=25", "M=0"])
    outages = {i: ((50.0, 55.0),) for i in range(5)}
    summary, got = fly(tmp_path, "outage5", s, "cooperative", 4, outages=outages)
    assert summary["error"] is None
    assert got == direct(tmp_path, s, "cooperative", 4)


def test_a_signed_lockstep_run_equals_the_direct_run_and_refuses_nothing(tmp_path):
    """Built-in vehicles and the ground share a signing key: every frame is signed, none
    is refused, and the run is the direct one."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=12", "pkill=0.4"])
    summary, got = fly(tmp_path, "signed", s, "cooperative", 5, signing_key=bytes(range(32)))
    assert summary["error"] is None
    assert got == direct(tmp_path, s, "cooperative", 5)
    link = summary["link"]
    assert link["unsigned"] == link["bad_signature"] == link["replayed"] == link["spoofed"] == 0


@pytest.mark.parametrize("sets, loss, strategy", [
    (["comm_range=3", "comm_loss=0.3"], 0.0, "cooperative"),
    (["comm_range=3", "comm_loss=0.3"], 0.2, "cooperative"),
    (["comm_range=4", "comm_delay=1", "comm_relay=true"], 0.0, "cooperative"),
    (["comm_range=3", "comm_loss=0.3"], 0.0, "coordinated"),
], ids=["radio", "radio-and-link-loss", "relay-and-delay", "coordinated"])
def test_lockstep_with_a_radio_equals_the_direct_run(tmp_path, sets, loss, strategy):
    """One planner per vehicle on the ground, each fed only what the radio delivers from
    the cells the vehicles report: the same run.csv as the direct runner, columns and all."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=15", "pkill=0.5", *sets])
    summary, got = fly(tmp_path, "net", s, strategy, 3, loss=loss)
    assert summary["error"] is None
    assert got[0][-3:] == ["local_uncertainty", "messages_sent", "messages_delivered"]
    assert got == direct(tmp_path, s, strategy, 3)
    assert summary["world"]["kills"], "the comparison should see deaths"
    with open(tmp_path / f"direct-{strategy}-3" / "summary.json") as f:
        by_direct = json.load(f)["vehicles"]
    assert [v["network"] for v in summary["vehicles"]] == [v["network"] for v in by_direct]


@pytest.mark.parametrize("sets", [
    ["comm_range=0", "comm_loss=1"],
    ["comm_loss=0.5", "comm_delay=1", "comm_relay=true"],
], ids=["alone", "lossy-relay-delay"])
def test_free_running_with_a_radio_each_vehicle_hears_only_what_reaches_it(tmp_path, sets):
    """Free-running, one planner per vehicle on the ground, messages in wall time. 15
    steps x 5 senders x 4 receivers = 300 draws at loss 0.5: the delivered fraction's sd
    is 0.029; the bound 0.15 is 5 of them."""
    s = sc.apply_sets(sc.preset("paper"), ["T_f=15", "M=0", *sets])
    summary, got = fly(tmp_path, "free-net", s, "cooperative", 2, lockstep=False, speedup=30)
    assert summary["error"] is None
    head = got[0]
    assert head[-3:] == ["local_uncertainty", "messages_sent", "messages_delivered"]
    body = [dict(zip(head, r)) for r in got[1:]]
    assert [int(r["t"]) for r in body] == list(range(16))
    assert [int(r["messages_sent"]) for r in body] == [0] + [5] * 15
    delivered = sum(int(r["messages_delivered"]) for r in body)
    net = [v["network"] for v in summary["vehicles"]]
    assert sum(v["received"] for v in net) == delivered
    if "comm_loss=1" in sets:
        assert delivered == 0 and all(v["mean_map_disagreement"] > 0 for v in net)
        # alone, each vehicle's own map knows only its own cells: more uncertain than the fused
        assert all(float(r["local_uncertainty"]) > float(r["uncertainty"]) for r in body[2:])
    else:
        assert abs(delivered / (15 * 5 * 4) - 0.5) < 0.15
        assert sum(v["relayed_observations"] for v in net) > 0
