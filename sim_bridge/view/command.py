"""The view's part of the command line: ``--view [HOST:]PORT`` of ``coopsearch run`` and
``demo``, and ``coopsearch view DIR``. Every error here is one line and exit status 2."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Any

from .address import DEFAULT_REPLAY_PORT, ViewError, parse_address
from .record import RecordingError


def view_address(text: str) -> tuple[str, int]:
    """argparse type of ``--view``."""
    try:
        return parse_address(text)
    except ViewError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _cli_error(e: Exception) -> Exception:
    from mission_ctrl.cli import CliError

    return CliError(f"--view {e}")


def start_view(address: tuple[str, int] | None) -> Any:
    """The started live server of ``--view`` (None without it); says its URL."""
    if address is None:
        return None
    from .server import ViewServer

    try:
        server = ViewServer(*address).start()
    except ViewError as e:
        raise _cli_error(e) from None
    print(f"coopsearch: view at {server.url}", flush=True)
    return server


def _serve_until_stopped(announce: str) -> None:
    """Say ``announce``, then serve until Ctrl-C or SIGTERM (which end it quietly). The
    handler is in place before the words go out: whoever read them may stop us at once."""
    from ..stopping import Terminated, sigterm_raises

    with sigterm_raises():
        try:
            print(announce, flush=True)
            while True:
                threading.Event().wait(3600)
        except (KeyboardInterrupt, Terminated):
            print("", file=sys.stderr)


def after_run(server: Any, out: Path | None) -> None:
    """The run is over: say how to replay it; at a terminal (standard input and output),
    the page stays up, showing the replay of the run, until Ctrl-C. The server is
    stopped at the end."""
    try:
        if out is None or not (Path(out) / "view.jsonl.gz").is_file():
            return
        print(f"replay: coopsearch view {out}")
        if server is None or not (sys.stdin.isatty() and sys.stdout.isatty()):
            return  # a script's run: done
        from .replay import load_run

        server.use_replay(load_run(Path(out)))
        _serve_until_stopped(f"coopsearch: the view stays up at {server.url} (the run's "
                             "replay); Ctrl-C to end")
    finally:
        if server is not None:
            server.stop()


def add_view_command(sub: Any, run: Any) -> None:
    p = sub.add_parser(
        "view", help="replay a finished run in the browser",
        description="Serve the page of the live view (coopsearch run --view) for a run's "
        "folder, in replay mode: play, pause and a step slider. Serves until Ctrl-C.",
    )
    p.add_argument("dir", type=Path, help="the run's folder (it holds view.jsonl.gz)")
    p.add_argument("--view", type=view_address, default=str(DEFAULT_REPLAY_PORT),
                   metavar="[HOST:]PORT",
                   help=f"where to serve the page; port 0: any free one (default: "
                   f"127.0.0.1:{DEFAULT_REPLAY_PORT})")
    p.set_defaults(func=run)


def cmd_view(args: argparse.Namespace) -> int:
    from mission_ctrl.cli import CliError

    from .replay import load_run
    from .server import ViewServer

    try:
        replay = load_run(args.dir)
    except RecordingError as e:
        raise CliError(str(e)) from None
    server = ViewServer(*args.view)
    server.use_replay(replay)
    try:
        server.start()
    except ViewError as e:
        raise _cli_error(e) from None
    info = replay.info()
    try:
        _serve_until_stopped(
            f"coopsearch: replay of {args.dir} ({info['steps']} steps"
            + (f"; {info['dropped']} malformed lines dropped" if info["dropped"] else "")
            + f") at {server.url}; Ctrl-C to end")
    finally:
        server.stop()
    return 0
