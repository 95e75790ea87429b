"""Real autopilots in place of the fake one: ArduCopter SITL and PX4 SITL (its built-in
SIH simulator, no Gazebo), started as the tests start fake vehicles.

Each stack is one small class in a registry (:data:`STACKS`, ``@register_stack``): where
its binaries are (environment variables, as ``. sitl/env.sh`` or a user's own build sets
them), which ports an instance number binds, how an instance is started and where the
ground reaches it. :func:`start_sitl` starts ``n`` instances, each in its own working
folder, on instance numbers that no other process of the machine holds: every instance is
claimed by an exclusive lock file and by binding its ports first, so parallel test
workers never share one. :meth:`SitlVehicle.stop` ends one (SIGTERM, then SIGKILL).

- ``ardupilot``: ``ARDUPILOT_SITL_BIN`` (``build/sitl/bin/arducopter``) and
  ``ARDUPILOT_SITL_DEFAULTS`` (``Tools/autotest/default_params/copter.parm``; without it a
  copter refuses to arm). Instance ``i`` serves MAVLink on TCP 5760 + 10 i (``tcp``) or
  sends it to a free UDP port of the ground's (``udp``: ``--serial0 udpclient:``).
- ``px4``: ``PX4_SITL_BIN`` (``bin/px4``) and ``PX4_SITL_ETC`` (its ``etc`` tree).
  Instance ``i`` (0-9: only those have an offboard port of their own) has system id
  ``i + 1`` and sends to UDP 14540 + i (and to 14550, the GCS link all instances share).
  PX4's startup script sets that system id after every override, so a PX4 instance's
  system id is its instance number + 1, whatever ``first_sysid`` asks.

An instance that is busy is waited for (``claim_timeout``), so that tests that start more
instances than are free at once queue instead of failing.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, ClassVar, Iterator, Sequence

from .testing import free_udp_port

HOME = (47.397742, 8.545594, 488.0)  # as in ArduPilot's and PX4's own examples
LOCK_DIR = Path(tempfile.gettempdir()) / "coopsearch-sitl-locks"


class SitlError(RuntimeError):
    """A SITL that cannot be started: a variable not set, no free instance, an early exit."""


@dataclass(frozen=True)
class Launch:
    """How one instance is started, and where the ground reaches it."""

    argv: list[str]
    env: dict[str, str]
    connect: str  # the ground's pymavlink endpoint (``tcp:127.0.0.1:5760``, ``udpin:...``)


class SitlStack:
    """One real flight stack; subclasses register with :func:`register_stack`."""

    name: ClassVar[str] = ""
    autopilot: ClassVar[str] = ""  # the matching fake flavour (``fake-autopilot --autopilot``)
    variables: ClassVar[tuple[str, ...]] = ()  # environment variables it needs
    instances: ClassVar[range] = range(0)
    transports: ClassVar[tuple[str, ...]] = ("udp",)

    def missing(self) -> str | None:
        """The first required variable that is not set (or names no file), else None."""
        for var in self.variables:
            if not os.environ.get(var) or not Path(os.environ[var]).exists():
                return var
        return None

    def ports(self, instance: int) -> list[tuple[int, int]]:
        """(socket type, port) pairs the instance binds, or the ground listens on for it."""
        raise NotImplementedError

    def sysid_of(self, instance: int, asked: int) -> int:
        """The system id an instance will have when ``asked`` was asked for."""
        return asked

    def launch(self, instance: int, sysid: int, home: tuple[float, float, float], speedup: float,
               transport: str, params: dict[str, float]) -> Launch:
        raise NotImplementedError


STACKS: dict[str, SitlStack] = {}


def register_stack(cls: type[SitlStack]) -> type[SitlStack]:
    """Class decorator: make a stack available as ``STACKS[cls.name]``."""
    if cls.name in STACKS:
        raise ValueError(f"SITL stack {cls.name!r} registered twice")
    STACKS[cls.name] = cls()
    return cls


def get_stack(name: str) -> SitlStack:
    try:
        return STACKS[name]
    except KeyError:
        raise SitlError(f"unknown SITL stack {name!r} (known: {', '.join(STACKS)})") from None


@register_stack
class ArduPilotSitl(SitlStack):
    name = "ardupilot"
    autopilot = "ardupilot"
    variables = ("ARDUPILOT_SITL_BIN", "ARDUPILOT_SITL_DEFAULTS")
    instances = range(0, 60)
    transports = ("udp", "tcp")

    def ports(self, instance: int) -> list[tuple[int, int]]:
        base = 5760 + 10 * instance  # SERIAL0..2 on TCP; RC input and the sim's UDP ports
        return [(socket.SOCK_STREAM, base + k) for k in range(4)] + [
            (socket.SOCK_DGRAM, 5501 + 10 * instance), (socket.SOCK_DGRAM, 9002 + 10 * instance),
            (socket.SOCK_DGRAM, 9005 + 10 * instance)]

    def launch(self, instance: int, sysid: int, home: tuple[float, float, float], speedup: float,
               transport: str, params: dict[str, float]) -> Launch:
        argv = [os.environ["ARDUPILOT_SITL_BIN"], "--model", "+", "--speedup", f"{speedup:g}",
                "-I", str(instance), "--sysid", str(sysid),
                "--home", f"{home[0]},{home[1]},{home[2]},0",
                "--defaults", os.environ["ARDUPILOT_SITL_DEFAULTS"]]
        if transport == "tcp":
            connect = f"tcp:127.0.0.1:{5760 + 10 * instance}"
        else:
            port = free_udp_port()
            argv += ["--serial0", f"udpclient:127.0.0.1:{port}"]
            connect = f"udpin:127.0.0.1:{port}"
        return Launch(argv, {}, connect)


@register_stack
class Px4Sitl(SitlStack):
    name = "px4"
    autopilot = "px4"
    variables = ("PX4_SITL_BIN", "PX4_SITL_ETC")
    instances = range(0, 10)  # 10 and up share one offboard port (14549)

    def sysid_of(self, instance: int, asked: int) -> int:
        return instance + 1  # rcS: param set MAV_SYS_ID $((px4_instance+1)), after overrides

    def ports(self, instance: int) -> list[tuple[int, int]]:
        return [(socket.SOCK_DGRAM, p + instance) for p in (14540, 14580, 18570, 14280, 13030, 19450)]

    def launch(self, instance: int, sysid: int, home: tuple[float, float, float], speedup: float,
               transport: str, params: dict[str, float]) -> Launch:
        env = {"PX4_SIMULATOR": "sihsim", "PX4_SYS_AUTOSTART": "10040", "HEADLESS": "1",
               "PX4_HOME_LAT": f"{home[0]}", "PX4_HOME_LON": f"{home[1]}", "PX4_HOME_ALT": f"{home[2]}",
               "PX4_SIM_SPEED_FACTOR": f"{speedup:g}", "PX4_PARAM_SDLOG_MODE": "-1"}
        env.update({f"PX4_PARAM_{k}": f"{v:g}" for k, v in params.items()})
        argv = [os.environ["PX4_SITL_BIN"], "-i", str(instance), "-d", os.environ["PX4_SITL_ETC"]]
        return Launch(argv, env, f"udpin:127.0.0.1:{14540 + instance}")


def _ports_free(ports: Sequence[tuple[int, int]]) -> bool:
    for kind, port in ports:
        s = socket.socket(socket.AF_INET, kind)
        try:
            if kind == socket.SOCK_STREAM:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
        finally:
            s.close()
    return True


def _try_claim(stack: SitlStack, i: int) -> IO[str] | None:
    """The held lock of instance ``i`` if it and its ports are free, else None."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    f = open(LOCK_DIR / f"{stack.name}-{i}.lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    if _ports_free(stack.ports(i)):
        return f
    f.close()
    return None


def _first_free(stack: SitlStack, candidates: Sequence[int], timeout: float,
                what: str) -> tuple[int, IO[str]]:
    """The first of ``candidates`` that is free, with its held lock file, waiting up to
    ``timeout`` s while others hold them all."""
    deadline = time.monotonic() + timeout
    while True:
        for i in candidates:
            lock = _try_claim(stack, i)
            if lock is not None:
                return i, lock
        if time.monotonic() > deadline:
            raise SitlError(f"{stack.name} SITL: {what} free within {timeout:g} s (held, or "
                            "its ports in use)")
        time.sleep(0.5)


def _claim_exact(stack: SitlStack, i: int, timeout: float) -> tuple[int, IO[str]]:
    """Instance ``i`` itself (a PX4 instance's number fixes its system id)."""
    if i not in stack.instances:
        raise SitlError(f"{stack.name} SITL: no instance {i} (it has "
                        f"{stack.instances.start}-{stack.instances.stop - 1})")
    return _first_free(stack, [i], timeout, f"instance {i} not")


def _claim(stack: SitlStack, taken: set[int], timeout: float) -> tuple[int, IO[str]]:
    """The first free instance number not in ``taken``."""
    return _first_free(stack, [i for i in stack.instances if i not in taken], timeout,
                       f"no instance of {stack.instances.start}-{stack.instances.stop - 1}")


@dataclass
class SitlVehicle:
    """One running SITL instance."""

    stack: str
    instance: int
    sysid: int
    connect: str  # where the ground reaches it (pymavlink form)
    workdir: Path
    process: subprocess.Popen
    lock: IO[str] = field(repr=False)
    log: IO[bytes] = field(repr=False)

    @property
    def pymavlink_url(self) -> str:
        return self.connect

    @property
    def mavsdk_url(self) -> str:
        kind, host, port = self.connect.split(":")
        return f"udpin://{host}:{port}" if kind == "udpin" else f"tcp://{host}:{port}"

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def kill(self) -> None:
        """SIGKILL, as a vehicle shot down stops talking at once."""
        if self.alive:
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(10)

    def stop(self, timeout: float = 10.0) -> None:
        """SIGTERM (PX4 and ArduPilot stop cleanly), SIGKILL after ``timeout`` s."""
        try:
            if self.alive:
                os.killpg(self.process.pid, signal.SIGTERM)
                try:
                    self.process.wait(timeout)
                except subprocess.TimeoutExpired:
                    os.killpg(self.process.pid, signal.SIGKILL)
                    self.process.wait(10)
        except ProcessLookupError:
            pass
        finally:
            self.log.close()
            self.lock.close()

    def output(self) -> str:
        """What the instance printed (for a failing test's message)."""
        try:
            return (self.workdir / "sitl.log").read_text(errors="replace")[-4000:]
        except OSError:
            return ""


def start_sitl(stack_name: str, n: int = 1, first_sysid: int = 1, *, home: tuple[float, float, float] = HOME,
               speedup: float = 5.0, transport: str = "udp", workdir: Path | None = None,
               params: dict[str, float] | None = None,
               claim_timeout: float = 300.0, instances: Sequence[int] | None = None) -> list[SitlVehicle]:
    """Start ``n`` instances of a stack (system ids ``first_sysid``..), each in a folder of
    its own under ``workdir`` (a new temporary one by default). They boot on their own;
    the ground waits for their heartbeats and readiness as it would for real vehicles.
    ``instances``: these instance numbers (``n`` of them) instead of the first free ones,
    each waited for while another process holds it."""
    stack = get_stack(stack_name)
    if instances is not None and len(instances) != n:
        raise SitlError(f"{stack.name} SITL: {n} instances asked for, {len(instances)} instance numbers given")
    missing = stack.missing()
    if missing:
        raise SitlError(f"{stack.name} SITL: set {missing} (see docs/testing.md)")
    if transport not in stack.transports:
        raise SitlError(f"{stack.name} SITL: no {transport!r} link (it has {', '.join(stack.transports)})")
    base = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="coopsearch-sitl-"))
    out: list[SitlVehicle] = []
    try:
        for k in range(n):
            if instances is None:
                instance, lock = _claim(stack, {v.instance for v in out}, claim_timeout)
            else:
                instance, lock = _claim_exact(stack, instances[k], claim_timeout)
            sysid = stack.sysid_of(instance, first_sysid + k)
            launch = stack.launch(instance, sysid, home, speedup, transport, dict(params or {}))
            wd = base / f"{stack.name}-{instance}"
            wd.mkdir(parents=True, exist_ok=True)
            log = open(wd / "sitl.log", "wb")
            proc = subprocess.Popen(launch.argv, cwd=wd, env={**os.environ, **launch.env},
                                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            out.append(SitlVehicle(stack.name, instance, sysid, launch.connect, wd, proc, lock, log))
        for v in out:
            if v.process.poll() is not None:
                raise SitlError(f"{stack.name} SITL instance {v.instance} exited at once: {v.output()}")
    except BaseException:
        stop_all(out)
        raise
    return out


def stop_all(vehicles: Sequence[SitlVehicle]) -> None:
    """Stop every instance (SIGTERM to all first, then wait for each)."""
    for v in vehicles:
        if v.alive:
            try:
                os.killpg(v.process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    for v in vehicles:
        v.stop()


@contextlib.contextmanager
def hold_instances(stack_name: str, instances: Sequence[int], timeout: float = 300.0) -> Iterator[None]:
    """Hold the locks of these instance numbers (each waited for while another process
    holds it, and its ports free) for the ``with`` block: for SITL started by other means,
    such as a recipe on fixed instance numbers, so that nothing else of the machine that
    claims instances here starts on them meanwhile."""
    stack = get_stack(stack_name)
    locks: list[IO[str]] = []
    try:
        for i in instances:
            locks.append(_claim_exact(stack, i, timeout)[1])
        yield
    finally:
        for lock in locks:
            lock.close()
