"""Ray for ``walter sweep``: start a local instance or connect to a cluster, and stop.

Local (no address): one CPU per core, no dashboard, bound to 127.0.0.1, started inside
the command and shut down at its end, including Ray's agent processes that a busy
machine leaves behind (``shutdown``). ``HOST:PORT``: the head of a cluster started with
``ray start --head --port PORT``; a malformed, unreachable or non-Ray address is a
one-line ``UserError`` before anything is written.
"""
from __future__ import annotations

import contextlib
import ipaddress
import logging
import os
import signal
import socket
import time
from pathlib import Path

from modules.errors import UserError


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _host_port(address: str) -> tuple[str, int]:
    host, sep, port = address.strip().rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UserError(f"--address {address!r}: expected HOST:PORT of a Ray head node "
                        "(e.g. 10.0.0.5:6379, as printed by `ray start --head`)")
    return host, int(port)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    with contextlib.suppress(ValueError):
        return ipaddress.ip_address(host).is_loopback
    return False


def _probe(address: str, host: str, port: int, timeout_s: float = 5.0) -> None:
    """Fail fast unless an HTTP/2 (gRPC, as Ray's GCS) server answers at host:port."""
    hint = f"start one there with `ray start --head --port {port}`"
    try:
        conn = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as exc:
        raise UserError(f"--address {address!r}: cannot reach a Ray cluster there "
                        f"({exc.strerror or exc}); {hint}") from None
    with conn:
        try:
            # HTTP/2 client preface + empty SETTINGS frame; a gRPC server answers SETTINGS
            conn.sendall(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0]))
            head = conn.recv(9)
        except OSError as exc:
            head, reason = b"", exc.strerror or str(exc)
        else:
            reason = "no reply" if not head else "not a gRPC server"
    if len(head) < 4 or head[3] != 4:
        raise UserError(f"--address {address!r}: no Ray cluster answers there ({reason}); {hint}")


def connect(address: str | None) -> None:
    """Start a local Ray (``address`` None) or connect to the cluster at HOST:PORT.

    Any failure is a one-line UserError. On this machine only (local, or a loopback
    address) Ray is kept on 127.0.0.1: ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` makes it
    use the loopback address instead of the network interface's (read when ray is first
    imported). Usage statistics are off.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    host_port = None if address is None else _host_port(address)
    if host_port is None or _is_loopback(host_port[0]):
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    if host_port is not None and not os.environ.get("RAY_USE_TLS"):
        _probe(address, *host_port)
    import ray  # noqa: PLC0415

    quiet = {"log_to_driver": False, "logging_level": logging.ERROR}
    try:
        if host_port is None:
            ray.init(address="local", num_cpus=os.cpu_count() or 1, include_dashboard=False,
                     object_store_memory=128 * 2**20, **quiet)
        else:
            ray.init(address=f"{host_port[0]}:{host_port[1]}", **quiet)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - ray raises many kinds (and exits)
        with contextlib.suppress(Exception):
            ray.shutdown()
        where = "starting a local Ray" if address is None else f"--address {address!r}"
        raise UserError(f"{where}: {one_line(exc)}") from None


def _proc_start(pid: int) -> str | None:
    """Start time of process ``pid`` (field 22 of /proc/PID/stat), None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _node_children() -> list[tuple[int, str]]:
    """(pid, start time) of the processes the local Ray node's daemons started."""
    import ray  # noqa: PLC0415

    node = getattr(ray._private.worker, "_global_node", None)  # noqa: SLF001
    if node is None or not Path("/proc").is_dir():
        return []
    daemons = {info.process.pid for infos in node.all_processes.values() for info in infos}
    children = []
    for d in Path("/proc").iterdir():
        with contextlib.suppress(OSError, IndexError, ValueError):
            if d.name.isdigit() and int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) in daemons:
                children.append((int(d.name), _proc_start(int(d.name))))
    return children


def shutdown(*, local: bool, grace_s: float = 5.0) -> None:
    """Disconnect; for a local instance also end what Ray started and left running.

    ``ray.shutdown`` gives its raylet one second before SIGKILL; on a busy machine that
    orphans the raylet's agents (DashboardAgent, RuntimeEnvAgent). Those processes,
    recorded before the shutdown by PID and start time, get ``grace_s`` to exit and are
    then killed; nothing else is touched.
    """
    import ray  # noqa: PLC0415

    children = []
    if local:
        with contextlib.suppress(Exception):
            children = _node_children()
    ray.shutdown()
    end = time.monotonic() + grace_s
    while children and time.monotonic() < end:
        children = [(p, s) for p, s in children if s is not None and _proc_start(p) == s]
        time.sleep(0.1)
    for pid, start in children:
        if start is not None and _proc_start(pid) == start:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
