"""The meshcat server of a :class:`~snake_pin.viz.SnakeViewer`, run as a script.

``python -u _meshcat_server.py --host HOST`` (started by
:func:`snake_pin.viz.meshcat_viewer._start_server`, never imported) runs meshcat's
ZMQ/websocket bridge with two differences from ``python -m meshcat.servers.zmqserver``:

* the web server (port 7000 or the next free one) listens on HOST only (meshcat's
  own listens on every interface); the ZMQ socket (port 6000 or the next free one)
  listens on 127.0.0.1 only, whatever HOST is, since only the parent connects to it;
* it exits as soon as its standard input reaches end of file. The parent holds the
  only write end of that pipe; the kernel closes it when the parent process ends,
  however it ends (SIGKILL included), so the server never outlives the process
  that started it.

It prints ``zmq_url=...`` and ``web_url=...`` (one line each), then sends its own
output to /dev/null, so that nothing it prints later can fill a pipe nobody reads.
"""

import os
import sys

# Run as a script, Python puts this folder first on sys.path: its html.py would then
# hide the standard library's html (which tornado imports). Drop it before any import.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import argparse  # noqa: E402
import ipaddress  # noqa: E402
import socket  # noqa: E402
import threading  # noqa: E402

_ZMQ_HOST = "127.0.0.1"


def _exit_with_parent() -> None:
    """Read standard input until end of file (the parent is gone), then exit at once."""
    try:
        while sys.stdin.buffer.read(65536):
            pass
    except (OSError, ValueError):
        pass
    os._exit(0)


def _check_host(host: str) -> None:
    """Exit 2 with one line on stderr unless ``host`` is an address of this machine."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((host, 0))
    except OSError as exc:
        print(f"cannot listen on {host}: {exc.strerror or exc}", file=sys.stderr, flush=True)
        os._exit(2)  # not sys.exit: the thread reading stdin would block the shutdown


def _url_host(host: str) -> str:
    """The host part of the printed URL: a wildcard address becomes the loopback one."""
    address = ipaddress.ip_address(host) if host != "localhost" else None
    if address is not None and address.is_unspecified:
        return "127.0.0.1" if address.version == 4 else "[::1]"
    return f"[{host}]" if address is not None and address.version == 6 else host


def _bridge(host: str):
    """meshcat's bridge, its web server bound to ``host``, its ZMQ socket to 127.0.0.1."""
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class Bridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=host, **kwargs)
            return app

    bridge = Bridge(host=_ZMQ_HOST)
    bridge.web_url = f"http://{_url_host(host)}:{bridge.fileserver_port}/static/"
    return bridge


def main() -> None:
    """Start the bridge, print its URLs, serve until the parent is gone."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    args = parser.parse_args()
    _check_host(args.host)
    threading.Thread(target=_exit_with_parent, daemon=True).start()
    bridge = _bridge(args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    try:
        main()
    except Exception as exc:  # one line for the parent's error message, then exit at once
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        os._exit(1)
    os._exit(0)
