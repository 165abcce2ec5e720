"""The meshcat server a :class:`~snake_pin.viz.SnakeViewer` owns: :func:`start_server`.

The server is ``_meshcat_server.py`` (meshcat's own bridge) in a subprocess. Its web
page listens on one interface, 127.0.0.1 unless ``host`` says otherwise; its ZMQ
command socket always on 127.0.0.1. Its standard input is a pipe from this process:
when this process ends, even by SIGKILL, the kernel closes the pipe and the server
exits, so no server outlives the viewer's process.
"""

from __future__ import annotations

import atexit
import ipaddress
import os
import select
import subprocess
import sys
import time
from pathlib import Path

from ..errors import ViewerError

__all__ = ["DEFAULT_HOST", "check_host", "start_server"]

#: Interface the viewer's web server listens on by default (this machine only).
DEFAULT_HOST = "127.0.0.1"
_SCRIPT = Path(__file__).with_name("_meshcat_server.py")
_START_TIMEOUT = 60.0  # [s] longest wait for the server's URLs


def check_host(host) -> str:
    """``host`` if it is an IP address literal or ``"localhost"``, else ViewerError.

    ``"0.0.0.0"`` (or ``"::"``) listens on every interface: anyone who can reach this
    machine then sees the scene.
    """
    if host == "localhost":
        return host
    try:
        return str(ipaddress.ip_address(host))
    except (TypeError, ValueError):
        reason = (f"must be an IP address of this machine (127.0.0.1, 0.0.0.0 for every "
                  f"interface, ...) or 'localhost', got {host!r}")  # fmt: skip
        raise ViewerError(f"host {reason}", "host", reason) from None


def _kill(proc: subprocess.Popen) -> None:
    """Kill and reap ``proc``; close its pipes."""
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    for stream in (proc.stdin, proc.stdout, proc.stderr):
        if stream is not None and not stream.closed:
            stream.close()


def _read_urls(proc: subprocess.Popen) -> tuple[str, str]:
    """The ``zmq_url=`` and ``web_url=`` lines the server prints, within _START_TIMEOUT."""
    found: dict[str, str] = {}
    deadline = time.monotonic() + _START_TIMEOUT
    out = proc.stdout
    if out is None:  # not started with stdout=PIPE
        raise ViewerError("the meshcat server's output is not a pipe")
    while len(found) < 2:
        ready, _, _ = select.select([out], [], [], max(0.0, deadline - time.monotonic()))
        line = out.readline().decode("utf-8", "replace").strip() if ready else ""
        if not line:  # end of file (the server exited) or no answer in time
            if not ready and proc.poll() is None:
                proc.kill()
            proc.wait()
            err = proc.stderr.read() if proc.stderr is not None else b""
            lines = err.decode("utf-8", "replace").strip().splitlines()
            _kill(proc)
            why = lines[-1] if lines else f"no answer within {_START_TIMEOUT:g} s"
            raise ViewerError(f"the meshcat server did not start: {why}")
        key, sep, value = line.partition("=")
        if sep and key in ("zmq_url", "web_url"):
            found[key] = value
    return found["zmq_url"], found["web_url"]


def start_server(host: str = DEFAULT_HOST):
    """Start a meshcat server listening on ``host``; a ``meshcat.Visualizer`` connected to it.

    The server process is ``visualizer.window.server_proc`` (killed at interpreter exit,
    or when this process dies: see the module docstring).

    Raises:
        ViewerError: ``host`` is not an address (see :func:`check_host`) or the server
            does not start (e.g. ``host`` is not an address of this machine).
    """
    import meshcat
    from meshcat.visualizer import ViewerWindow

    host = check_host(host)
    env = dict(os.environ, PYTHONPATH=str(Path(meshcat.__file__).resolve().parents[1]))
    proc = subprocess.Popen(  # noqa: S603 (our own script, no shell)
        [sys.executable, "-u", str(_SCRIPT), "--host", host],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,  # a terminal's Ctrl-C is the parent's to handle
    )
    zmq_url, web_url = _read_urls(proc)
    atexit.register(_kill, proc)
    window = ViewerWindow.__new__(ViewerWindow)  # as ViewerWindow(start_server=True) sets it
    window.server_proc, window.zmq_url, window.web_url = proc, zmq_url, web_url
    window.connect_zmq()
    print("You can open the visualizer by visiting the following URL:")
    print(web_url)
    return meshcat.Visualizer(window=window)
