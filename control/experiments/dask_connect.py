"""Connect to a Dask scheduler given by its address, within a time bound, or fail in one line.

``distributed.Client(address, timeout=T)`` bounds only the transport's connect: the comm
handshake that follows waits for ever on a peer that accepts the connection and says
nothing, a peer that sends other bytes makes it allocate what their first 8 bytes claim
(``MemoryError`` for exabytes) or fail inside ``struct``, and a Client whose start failed
blocks for ``2 T`` in its ``__del__``. So :func:`connect_client` first checks the address
itself: the scheme has a usable comm backend, then, in a private event loop on a daemon
thread and within ``T`` seconds in all, the transport connects (refusals are retried until
the bound, as distributed does), both sides exchange Dask's handshake and the peer answers
the ``identity`` request as a scheduler. Only then does it start the Client, itself bounded
by ``T`` (on a daemon thread, so that a start that hangs or fails cannot hold this one).
Nothing is sent but the handshake and that one request (``close=True``: the scheduler
closes the connection after it).
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from typing import Any

from ..errors import ExperimentError

__all__ = ["check_scheduler", "connect_client"]

#: Extra time given to a daemon thread beyond its own bound before it is abandoned [s].
_GRACE_S = 5.0

_HINT = "give the address that `dask scheduler` prints (tcp://HOST:PORT)"


class _NotDask(Exception):
    """The peer accepted the connection but does not speak as a Dask scheduler."""


def _what(exc: BaseException, limit: int = 160) -> str:
    """``Type: message`` on one line, at most ``limit`` characters of message (of the
    cause, for distributed's CommClosedError wrapping e.g. a ConnectionRefusedError)."""
    while type(exc).__name__ == "CommClosedError" and exc.__cause__ is not None:
        exc = exc.__cause__
    text = " ".join(str(exc).split())
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _error(message: str) -> ExperimentError:
    return ExperimentError(message, "scheduler")


def _connector(address: str):
    """The comm connector of ``address``'s scheme (no I/O).

    Raises:
        ExperimentError: The address is malformed or its scheme has no usable backend
            (``bogus://``, ``ucx://`` without its package, ...).
    """
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        return get_backend(scheme).get_connector(), loc
    except Exception as exc:  # ValueError (unknown scheme), TypeError, ImportError
        message = f"cannot use the scheduler address {address} ({_what(exc)}); {_HINT}"
        raise _error(message) from None


async def _connect(connector, loc: str, connection_args: dict, timeout: float):
    """The transport connection (no handshake); refusals are retried until ``timeout``."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while True:
        try:
            return await connector.connect(loc, deserialize=True, **connection_args)
        except OSError:
            if loop.time() + 0.2 >= deadline:
                raise
            await asyncio.sleep(0.2)


async def _identity(connector, loc: str, connection_args: dict, timeout: float, state: dict):
    comm = await _connect(connector, loc, connection_args, timeout)
    state["connected"] = True
    try:
        await comm.write(comm.handshake_info())
        await comm.read()  # the peer's handshake
        await comm.write({"op": "identity", "n_workers": 0, "reply": True, "close": True})
        reply = await comm.read()
    except asyncio.CancelledError:
        raise
    except Exception as exc:  # garbage: MemoryError, ValueError, struct.error, EOF...
        raise _NotDask(f"answered in something other than Dask's protocol ({_what(exc)})") from None
    finally:
        comm.abort()
    kind = reply.get("type") if isinstance(reply, dict) else None
    if not (isinstance(kind, str) and kind.endswith("Scheduler")):
        raise _NotDask(f"speaks Dask's protocol but is not a scheduler (it is {kind or reply!r})")
    return reply


def _in_thread(fn: Callable[[], Any], timeout: float, name: str) -> tuple[str, Any]:
    """Run ``fn`` on a daemon thread for at most ``timeout`` [s]: ``("ok", result)``,
    ``("error", exception)`` or ``("timeout", None)`` (the thread is then abandoned)."""
    box: list[tuple[str, Any]] = []

    def target() -> None:
        try:
            box.append(("ok", fn()))
        except BaseException as exc:  # reported to the caller, never raised in the thread
            exc.__traceback__ = None  # its frames may hold a half-started Client
            box.append(("error", exc))

    thread = threading.Thread(target=target, name=name, daemon=True)
    thread.start()
    thread.join(timeout)
    return box[0] if box else ("timeout", None)


def _run_probe(connector, loc: str, connection_args: dict, timeout: float, state: dict):
    """:func:`_identity` in a private event loop, all of it within ``timeout`` [s]."""
    loop = asyncio.new_event_loop()
    try:
        probe = _identity(connector, loc, connection_args, timeout, state)
        return loop.run_until_complete(asyncio.wait_for(probe, timeout))
    finally:
        loop.close()  # does not wait for the default executor (a stuck DNS lookup)


def check_scheduler(address: str, timeout: float, security=None) -> dict:
    """Check that a Dask scheduler answers at ``address`` within ``timeout`` [s].

    Args:
        address: Scheduler address, e.g. ``tcp://HOST:PORT``.
        timeout: Bound on connecting, the handshake and the identity request together [s].
        security: A ``distributed.Security`` (default: dask's configuration, as Client).

    Returns:
        The scheduler's identity (``type``, ``id``, ``address``, ...).

    Raises:
        ExperimentError: The scheme is unusable, nothing answers (``cannot connect to the
            Dask scheduler at ...``), or the peer is not a Dask scheduler (``not a Dask
            scheduler at ...``): one line each, within ``timeout`` + a few seconds.
    """
    from distributed import Security

    connector, loc = _connector(address)
    security = Security() if security is None else security
    args = security.get_connection_args("client")
    if address.startswith(("tls://", "wss://")) and args.get("ssl_context") is None:
        raise _error(
            f"cannot use the scheduler address {address}: it needs TLS, and dask's "
            "configuration has no client certificates (distributed.comm.tls.ca-file, "
            "distributed.comm.tls.client.cert and .key)"
        )
    state = {"connected": False}
    status, value = _in_thread(
        lambda: _run_probe(connector, loc, args, timeout, state), timeout + _GRACE_S, "dask-probe"
    )
    if status == "ok":
        return value
    if isinstance(value, _NotDask):
        raise _error(
            f"not a Dask scheduler at {address}: it accepted the connection but {value}; {_HINT}"
        )
    timed_out = status == "timeout" or isinstance(value, asyncio.TimeoutError)
    if timed_out and state["connected"]:
        raise _error(
            f"not a Dask scheduler at {address}: it accepted the connection but did not answer "
            f"Dask's handshake within {timeout:g} s; {_HINT}"
        )
    what = f"no answer within {timeout:g} s" if timed_out else _what(value)
    raise _error(
        f"cannot connect to the Dask scheduler at {address} ({what}); start it first "
        "(`dask scheduler`) and give the address it prints (tcp://HOST:PORT)"
    )


def connect_client(address: str, timeout: float):
    """A ``distributed.Client`` of the scheduler at ``address``, checked and started within
    ``timeout`` [s] each (see :func:`check_scheduler`); it is not the default client.

    Raises:
        ExperimentError: As :func:`check_scheduler`, or the Client did not start within
            ``timeout`` (+ a few seconds) or failed to (e.g. a version mismatch).
    """
    from distributed import Client, Security

    security = Security()
    check_scheduler(address, timeout, security)
    status, value = _in_thread(
        lambda: Client(address, timeout=timeout, set_as_default=False, security=security),
        timeout + _GRACE_S,
        "dask-client-start",
    )
    if status == "ok":
        return value
    what = f"no answer within {timeout:g} s" if status == "timeout" else _what(value)
    raise _error(
        f"the Dask scheduler at {address} answered, but its client did not start ({what}); "
        f"check that it runs and that snake-pin's dask version matches the cluster's"
    )
