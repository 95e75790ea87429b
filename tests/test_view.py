"""The view: frames, the recording and its replay, the server, the command line, and the
page itself in headless Chromium (skipped when there is none)."""

from __future__ import annotations

import gzip
import json
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from fake_autopilot.testing import wait_until
from sim_bridge import api
from sim_bridge.cli import main
from sim_bridge.view.address import ViewError, parse_address
from sim_bridge.view.frame import api_state, only_own, recent_path
from sim_bridge.view.record import FILE, RecordingError, read_recording
from sim_bridge.view.replay import Replay, load_run, serve_replay
from sim_bridge.view.server import ViewServer

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


def _get(url: str, timeout: float = 10.0) -> dict:
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return json.loads(r.read())


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


class Gate:
    """A progress callback that holds the run at step ``hold`` until moved on."""

    def __init__(self, hold: int | None) -> None:
        self.hold, self.at = hold, -1
        self.cv = threading.Condition()

    def __call__(self, t: int, m: dict, *extra) -> None:
        with self.cv:
            self.at = t
            self.cv.notify_all()
            self.cv.wait_for(lambda: self.hold is None or t != self.hold, timeout=60)

    def move(self, hold: int | None) -> None:
        with self.cv:
            self.hold = hold
            self.cv.notify_all()


def _run_in_thread(out: Path, server: ViewServer, gate: Gate, **kw) -> tuple[threading.Thread, dict]:
    box: dict = {}

    def fly() -> None:
        try:
            box["res"] = api.run("paper", seed=2, out=out, progress=gate, view=server, **kw)
        except BaseException as e:  # reported by the test
            box["error"] = e
    th = threading.Thread(target=fly, daemon=True)
    th.start()
    return th, box


# -- pure parts ------------------------------------------------------------------------------

def test_an_address_is_port_or_host_and_port_and_nothing_else():
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:0") == ("0.0.0.0", 0)
    assert parse_address("[::1]:80") == ("::1", 80)
    for bad in ("", "abc", "host:", ":80", "1:99999", "-1"):
        with pytest.raises(ViewError):
            parse_address(bad)


def test_a_recent_path_gives_a_cell_held_on_consecutive_steps_once():
    assert recent_path([3, 4, 4, 4, 5, 4]) == [3, 4, 5, 4]


def test_a_recording_replays_every_step_of_the_run_and_its_final_state(tmp_path):
    out = tmp_path / "run"
    res = api.run("paper", seed=3, steps=40, out=out)
    rec = read_recording(out / FILE)
    assert rec.dropped == 0 and [s.t for s in rec.states] == list(range(41))
    assert [s.metrics["found"] for s in rec.states] == [r["found"] for r in res.rows]
    replay = Replay(rec)
    last = replay.frame(len(replay) - 1)
    summary = _summary(out)
    assert [(v["cell"], v["alive"]) for v in last["vehicles"]] == \
        [(v["cells"][-1], v["alive"]) for v in summary["vehicles"]]
    assert {k: last["metrics"][k] for k in ("found", "true", "false", "alive")} == \
        {k: summary["final"][k] for k in ("found", "true", "false", "alive")}
    assert len(last["maps"]["confirmed_true"]) == summary["final"]["true"]
    assert len(last["maps"]["confirmed_false"]) == summary["final"]["false"]
    assert last["done"] and not replay.frame(0)["done"]


def _maps_line_by_line(path: Path) -> list[dict[str, list[int]]]:
    """Every step's maps, read the plain way: each line's changes applied in turn."""
    import base64

    lines = gzip.decompress(path.read_bytes()).decode().splitlines()
    scene, maps, out = json.loads(lines[0]), {}, []
    C = scene["Lx"] * scene["Ly"]
    for line in lines[1:]:
        for k, v in json.loads(line)["d"].items():
            if isinstance(v, str):
                maps[k] = list(base64.b64decode(v))
            else:
                m = maps.setdefault(k, [0] * C)
                for c, level in zip(v[::2], v[1::2]):
                    m[c] = level
        out.append({k: list(v) for k, v in maps.items()})
    return out


def test_a_replay_rebuilds_every_steps_maps_while_holding_few_whole_ones(tmp_path):
    from sim_bridge.view.record import KEYFRAME

    api.run("paper", seed=4, steps=100, out=tmp_path / "run")
    rec = read_recording(tmp_path / "run" / FILE)
    plain = _maps_line_by_line(tmp_path / "run" / FILE)
    assert len(plain) == len(rec.states) == 101
    for i in [*range(0, 101, 7), KEYFRAME - 1, KEYFRAME, KEYFRAME + 1, 100]:
        st = rec.step(i)
        assert st.t == i and {k: v.tolist() for k, v in st.maps.items()} == plain[i], i
    held = {id(a): a.nbytes for m in rec._keys for a in m.values()}
    held.update({id(a): a.nbytes for ch in rec._changes for v in ch.values()
                 for a in (v if isinstance(v, tuple) else (v,))})
    whole = sum(len(v) for m in plain for v in m.values())  # every step's maps held whole
    assert sum(held.values()) < whole / 4


def test_a_recording_never_changes_the_runs_numbers(tmp_path):
    from sim_bridge.runs import run_direct

    s = api.scenario("paper", T_f=60, seed=5)
    run_direct(s, "cooperative", 5, tmp_path / "plain", record=False)
    with ViewServer() as server:
        api.run(s, out=tmp_path / "watched", view=server)
    a, b = tmp_path / "plain", tmp_path / "watched"
    assert not (a / FILE).exists() and (b / FILE).exists()
    assert (a / "run.csv").read_bytes() == (b / "run.csv").read_bytes()
    untimed = [{k: v for k, v in _summary(d).items() if k != "elapsed_s"} for d in (a, b)]
    assert untimed[0] == untimed[1]


def _bad_copy(src: Path, dst: Path, insert: list[str], cut: int = 0) -> Path:
    lines = gzip.decompress((src / FILE).read_bytes()).decode().splitlines(keepends=True)
    lines[2:2] = insert
    dst.mkdir()
    data = gzip.compress("".join(lines).encode())
    (dst / FILE).write_bytes(data[: len(data) - cut] if cut else data)
    return dst


def test_a_malformed_line_is_dropped_and_counted_and_a_cut_off_end_keeps_the_steps_before(tmp_path):
    api.run("paper", seed=1, steps=30, out=tmp_path / "run")
    bad = _bad_copy(tmp_path / "run", tmp_path / "bad",
                    ["not json\n", '{"t": 1, "s": [1]}\n', '{"t":2,"s":"x"}\n'])
    rec = read_recording(bad / FILE)
    assert rec.dropped == 3 and len(rec.states) == 31
    cut = read_recording(_bad_copy(tmp_path / "run", tmp_path / "cut", [], cut=40) / FILE)
    assert 0 < len(cut.states) < 31
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / FILE).write_bytes(b"not gzip at all")
    with pytest.raises(RecordingError):
        load_run(tmp_path / "junk")


def test_the_networked_model_gives_each_uav_its_own_maps_and_a_page_gets_the_one_it_asked(tmp_path):
    s = api.scenario("paper", sets=["comm_range=3"], T_f=20, seed=1)
    api.run(s, out=tmp_path / "run")
    replay = load_run(tmp_path / "run")
    assert replay.scene["own_maps"] is True
    fr = replay.frame(len(replay) - 1)
    assert sorted(fr["own"], key=int) == [str(i) for i in range(5)]
    one = only_own(fr, "2")
    assert list(one["own"]) == ["2"] and one["own_uavs"] == ["0", "1", "2", "3", "4"]
    assert fr["own"]["2"]["P"] != fr["maps"]["P"]  # a UAV out of range knows less
    assert "messages_sent" in fr["metrics"]


# -- the command line --------------------------------------------------------------------------

def _status(argv: list[str]) -> int:
    """``coopsearch ARGV``'s exit status (argparse's errors exit)."""
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


def test_view_options_that_cannot_be_served_end_with_one_line_and_status_2(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for address in ("nonsense", "127.0.0.1:70000", str(port), "192.0.2.1:0"):
            assert _status(["run", "--steps", "3", "--view", address, "--out",
                            str(tmp_path / "r"), "-q"]) == 2
            err = capsys.readouterr().err
            assert err.startswith("coopsearch: error: ") and err.count("\n") == 1, err
    assert not (tmp_path / "r").exists()


def test_view_of_a_folder_that_is_not_a_run_ends_with_one_line_and_status_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for d in (tmp_path / "empty", tmp_path / "missing"):
        assert _status(["view", str(d), "--view", "0"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("coopsearch: error: ") and err.count("\n") == 1, err


def test_a_run_with_view_says_its_url_and_how_to_replay_it_and_view_serves_the_replay(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--steps", "10",
                        "--view", "0", "--out", str(out), "-q"],
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr
    assert re.search(r"view at http://127\.0\.0\.1:\d+/", r.stdout)
    assert f"replay: coopsearch view {out}" in r.stdout
    p = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "view", str(out), "--view", "0"],
                         stdout=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        line = p.stdout.readline()
        url = re.search(r"at (http://\S+/);", line).group(1)
        state = _get(url + "api/state")
        assert state["mode"] == "replay" and state["step"] == 10
        assert state["metrics"]["found"] == _summary(out)["final"]["found"]
    finally:
        p.terminate()
        assert p.wait(20) == 0


# -- the server, without a browser ---------------------------------------------------------------

def _sse_frames(url: str, n: int, timeout: float = 20.0) -> list[dict]:
    """The first ``n`` frames of the stream."""
    frames = []
    with urllib.request.urlopen(url + "api/stream", timeout=timeout) as r:
        for raw in r:
            line = raw.decode().strip()
            if line.startswith("data: "):
                frames.append(json.loads(line[6:]))
                if len(frames) == n:
                    return frames
    return frames


def test_api_state_and_the_stream_follow_a_live_run(tmp_path):
    gate = Gate(hold=4)
    with ViewServer() as server:
        th, box = _run_in_thread(tmp_path / "run", server, gate, steps=30)
        wait_until(lambda: gate.at == 4, 30, "the run at step 4")
        wait_until(lambda: _get(server.url + "api/state")["step"] == 4, 10, "state at step 4")
        state = _get(server.url + "api/state")
        assert state["mode"] == "live" and len(state["vehicles"]) == 5
        v = state["vehicles"][0]
        assert {"cell", "x", "y", "heading", "alive"} <= set(v) and v["cell"] == v["y"] * 20 + v["x"]
        first = _sse_frames(server.url, 1)[0]
        assert first["frame"]["t"] == 4 and [r[0] for r in first["history"]] == [0, 1, 2, 3, 4]
        gate.move(9)
        wait_until(lambda: _get(server.url + "api/state")["step"] == 9, 10, "state at step 9")
        gate.move(None)
        th.join(60)
        assert "error" not in box
        final = wait_until(lambda: (s := _get(server.url + "api/state"))["done"] and s, 10)
        assert final["step"] == 30


def _stalled_reader(port: int) -> socket.socket:
    """A page that asks for the stream and never reads it."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    s.sendall(b"GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n")
    return s


def test_a_page_that_never_reads_does_not_slow_the_run(tmp_path):
    s = api.scenario("paper", sets=["Lx=60", "Ly=60"], T_f=150, seed=1)
    t0 = time.perf_counter()
    api.run(s, out=tmp_path / "alone")
    alone = time.perf_counter() - t0
    with ViewServer(fps=200) as server:
        readers = [_stalled_reader(server.port) for _ in range(3)]
        try:
            t0 = time.perf_counter()
            api.run(s, out=tmp_path / "watched", view=server)
            watched = time.perf_counter() - t0
            assert _get(server.url + "api/state")["step"] == 150  # still serving the others
        finally:
            for r in readers:
                r.close()
    assert watched < 2 * alone + 0.5, (alone, watched)  # a run held by the page would wait 10 s


@pytest.mark.parametrize("how", [
    {},
    pytest.param({"lockstep": False, "speedup": 20.0}, marks=pytest.mark.slow),
    pytest.param({"planners": "onboard"}, marks=pytest.mark.slow),
], ids=["lockstep", "free-running", "onboard"])
def test_a_mavlink_run_is_shown_live_and_recorded_and_its_replay_ends_as_its_summary(tmp_path, how):
    out, seen = tmp_path / "run", []
    with ViewServer() as server:
        def progress(t, m, *extra):
            if t == 3:
                seen.append(wait_until(lambda: (s := _get(server.url + "api/state"))["step"] == 3
                                       and s, 10, "state at step 3"))
        api.run("paper", steps=8, transport="mavlink", out=out, view=server, progress=progress,
                **how)
        final = _get(server.url + "api/state")
    assert seen and seen[0]["link"]["received"] > 0
    replay = load_run(out)
    last, summary = replay.frame(len(replay) - 1), _summary(out)
    assert final["done"] and final["step"] == last["t"] == summary["steps_done"]
    assert [v["alive"] for v in last["vehicles"]] == [v["alive"] for v in summary["vehicles"]]
    assert last["metrics"]["found"] == summary["final"]["found"]
    assert "received" in last["link"]


# -- the page, in headless Chromium ------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    sync = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not Path(CHROMIUM).exists():
        pytest.skip("no Chromium (apt-get install chromium) to open the page in")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, timeout=60_000)
        yield b
        b.close()


def _drawn(page) -> dict:
    return json.loads(page.inner_text("#drawn") or "{}")


def _pixel(page, x: int, y: int) -> list[int]:
    return page.evaluate("([x, y]) => Array.from(document.getElementById('map')"
                         ".getContext('2d').getImageData(x, y, 1, 1).data)", [x, y])


def _check_vehicles_drawn(page, vehicles: list[dict]) -> None:
    """The page draws each vehicle where ``vehicles`` says, in its colour."""
    drawn = _drawn(page)["vehicles"]
    assert [(d["cell"], d["x"], d["y"], d["alive"]) for d in drawn] == \
        [(v["cell"], v["x"], v["y"], v["alive"]) for v in vehicles]
    cells = [d["cell"] for d in drawn]
    for k, d in enumerate(drawn):
        if d["cell"] in cells[k + 1:]:
            continue  # another vehicle drawn over it
        rgb = _pixel(page, d["px"], d["py"])[:3]
        want = [int(d["color"][i: i + 2], 16) for i in (1, 3, 5)]
        assert max(abs(a - b) for a, b in zip(rgb, want)) < 40, (d, rgb)


def _step_is(page, t: int) -> None:
    page.wait_for_function(f"document.body.dataset.step === '{t}'", timeout=15_000)


def test_the_page_shows_the_live_run_where_the_api_says_and_its_replay_ends_as_the_summary(
        tmp_path, browser):
    ARTIFACTS.mkdir(exist_ok=True)
    out, gate = tmp_path / "run", Gate(hold=6)
    with ViewServer() as server:
        th, box = _run_in_thread(out, server, gate)
        page = browser.new_page(viewport={"width": 1100, "height": 720})
        try:
            page.goto(server.url, timeout=15_000)
            _step_is(page, 6)
            _check_vehicles_drawn(page, _get(server.url + "api/state")["vehicles"])
            gate.move(40)
            _step_is(page, 40)  # the step advances on the page
            _check_vehicles_drawn(page, _get(server.url + "api/state")["vehicles"])
            page.screenshot(path=str(ARTIFACTS / "view-live.png"))
            gate.move(None)
            th.join(60)
            assert "error" not in box
        finally:
            page.close()
    summary = _summary(out)
    with serve_replay(out) as server:
        page = browser.new_page(viewport={"width": 1100, "height": 720})
        try:
            page.goto(server.url, timeout=15_000)
            _step_is(page, 0)
            page.evaluate("() => { const s = document.getElementById('slider'); "
                          "s.value = s.max; s.dispatchEvent(new Event('input')); }")
            _step_is(page, summary["steps_done"])
            drawn = _drawn(page)["vehicles"]
            assert [(d["cell"], d["alive"]) for d in drawn] == \
                [(v["cells"][-1], v["alive"]) for v in summary["vehicles"]]
            f = summary["final"]
            assert f"{f['found']} ({f['true']} true, {f['false']} false)" in page.inner_text("#metrics")
            _check_vehicles_drawn(page, _get(server.url + "api/state")["vehicles"])
            page.screenshot(path=str(ARTIFACTS / "view-replay.png"))
        finally:
            page.close()
