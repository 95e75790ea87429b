"""The onboard planners' mesh: the simulated lockstep mesh (sim_bridge.sim_mesh) and a
planner's endpoint (mission_ctrl.onboard.mesh), on loopback, with garbage and forgeries."""

from __future__ import annotations

import socket
import time

import pytest

from fake_autopilot.testing import holds_for
from mission_ctrl.onboard.mesh import MeshLink
from mission_ctrl.onboard.news import StepNews, to_frames
from sim_bridge import scenario as sc
from sim_bridge.sim_mesh import SimMesh
from sim_bridge.radio import CommConfig

KEY = bytes(range(32))
GRID = sc.preset("paper").search.grid()
TEAM = [1, 2, 3]


def wait_until(cond, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def news_of(link: MeshLink, i: int, step: int, cell=(2, 0), terminated: bool = False) -> bytes:
    n = StepNews(i, step, GRID.cell(*cell), False, GRID.state(cell[0], cell[1] + 1, 0), terminated)
    return link.pack(to_frames(n, TEAM, GRID, link.session, link.next_seq()))


@pytest.fixture
def mesh_team(request):
    key = getattr(request, "param", None)
    mesh = SimMesh(CommConfig(comm_range=1e9), 0, TEAM, GRID, 10, signing_key=key).start()
    links = [MeshLink(f"udpout:127.0.0.1:{mesh.port}", s, TEAM, key) for s in TEAM]
    yield mesh, links
    for link in links:
        link.close()
    mesh.close()


def collect(links, until, timeout=10.0):
    got = {i: [] for i in range(len(links))}
    deadline = time.monotonic() + timeout
    while not until(got):
        assert time.monotonic() < deadline, "timed out"
        for i, link in enumerate(links):
            got[i] += link.receive(0.01)
    return got


def kinds(frames_list):
    return [f[0].get_type() for f in frames_list]


@pytest.mark.parametrize("mesh_team", [None, KEY], indirect=True, ids=["unsigned", "signed"])
def test_a_step_closes_when_every_planner_sent_its_news_and_each_hears_the_others(mesh_team):
    mesh, links = mesh_team
    for i, link in enumerate(links[:2]):
        link.send(news_of(link, i, 1, (2 + 5 * i, 0)))
    wait_until(lambda: mesh.state.counters.received >= 2)  # both news taken in
    holds_for(lambda: mesh.counts(1) is None, 0.5, "step 1 to stay open: the third is still to come")
    links[2].send(news_of(links[2], 2, 1, (12, 0)))
    wait_until(lambda: mesh.counts(1) is not None)
    assert mesh.counts(1) == (3, 6)
    got = collect(links, lambda g: all("COOPSEARCH_MESH_TICK" in kinds(v) for v in g.values()))
    for i, frames in got.items():
        senders = sorted(f[0].get_srcSystem() for f in frames
                         if f[0].get_type() == "COOPSEARCH_MESH_STATE")
        assert senders == [s for s in TEAM if s != TEAM[i]]


def test_garbage_strangers_forgeries_and_repeats_are_dropped_and_counted(mesh_team):
    mesh, links = mesh_team
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        target = ("127.0.0.1", mesh.port)
        links[1].heartbeat()  # system 2 is heard at its own address first
        wait_until(lambda: 1 in mesh.heard)
        raw.sendto(b"\xfd\x09garbage that is no frame", target)
        stranger = MeshLink(f"udpout:127.0.0.1:{mesh.port}", 99, [99])
        stranger.send(news_of(stranger, 0, 1))
        forger = MeshLink(f"udpout:127.0.0.1:{mesh.port}", 2, TEAM)  # claims system 2
        forger.send(news_of(forger, 1, 1))
        bad = links[0].pack([f for f in to_frames(StepNews(0, 1, 5, False, GRID.state(5, 1, 0),
                                                           False), TEAM, GRID, 1, 0)])
        links[0].send(bad[:10])  # truncated
        data = news_of(links[0], 0, 1)
        links[0].send(data)
        links[0].send(data)  # a repeat
        c = mesh.state.counters
        wait_until(lambda: c.bad_data >= 2 and c.unknown_system >= 1 and c.spoofed >= 1
                   and c.duplicates >= 1)
        assert c.received == 1 and mesh.counts(1) is None
        stranger.close()
        forger.close()
    finally:
        raw.close()


@pytest.mark.parametrize("mesh_team", [KEY], indirect=True)
def test_with_a_key_unsigned_news_is_refused_by_the_mesh_and_by_the_planners(mesh_team):
    mesh, links = mesh_team
    plain = MeshLink(f"udpout:127.0.0.1:{mesh.port}", 2, TEAM)  # the right id, no key
    try:
        plain.send(news_of(plain, 1, 1))
        wait_until(lambda: mesh.state.counters.unsigned >= 1)
        assert mesh.state.counters.received == 0
        # and a planner with the key takes no unsigned frame sent to it directly
        listener = links[0]
        plain.sock.sendto(news_of(plain, 1, 2), listener.sock.getsockname())
        deadline = time.monotonic() + 2.0
        while listener.counters.unsigned == 0 and time.monotonic() < deadline:
            assert listener.receive(0.05) == []
        assert listener.counters.unsigned >= 1
    finally:
        plain.close()


def test_a_planner_drops_repeated_news_it_already_has():
    a = MeshLink("udpin:127.0.0.1:0", 1, TEAM)
    b = MeshLink(f"udpout:127.0.0.1:{a.sock.getsockname()[1]}", 2, TEAM)
    try:
        data = news_of(b, 1, 3)
        for _ in range(3):
            b.send(data)
        got = []
        deadline = time.monotonic() + 5.0
        while a.counters.duplicates < 2 and time.monotonic() < deadline:
            got += a.receive(0.05)
        assert len(got) == 1 and a.counters.duplicates == 2
    finally:
        a.close()
        b.close()
