"""The async client of the service protocol (see :mod:`interpreter.protocol`).

One :class:`ServiceClient` is one WebSocket connection carrying many calls at once:
each call waits on its own future, keyed by request id, and a reader task routes
every incoming frame to it. A :class:`ServiceRegistry` maps the service ids a
program uses (``camera``, ``robot``, devices) to clients.
"""

from __future__ import annotations

import asyncio
import inspect
import itertools
import logging
import secrets
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from interpreter.protocol import (
    MAX_FRAME_BYTES,
    SUBPROTOCOL,
    Event,
    FrameError,
    Progress,
    Request,
    dumps,
    parse_server_frame,
)

log = logging.getLogger(__name__)

ProgressCallback = Callable[[dict[str, Any]], Any]
EventCallback = Callable[[Event], Any]

HEARTBEAT_INTERVAL_S = 0.2
"""Seconds between the client's WebSocket pings (its heartbeat)."""

HEARTBEAT_TIMEOUT_S = 0.6
"""A ping not answered within this many seconds declares the connection lost.

A connection cut without a close (cable pulled, peer frozen) is thus noticed within
``HEARTBEAT_INTERVAL_S + HEARTBEAT_TIMEOUT_S`` = 0.8 s (under 1 s with scheduling
delays on a loaded machine); a killed peer is noticed at once
(its socket closes). Time the event loop itself was blocked is not counted, so a busy
loop does not declare a healthy connection lost.
"""

_HEARTBEAT_STEP_S = 0.05


async def heartbeat(ws, interval: float, timeout: float, counting=lambda: True) -> bool:
    """Ping ``ws`` every ``interval`` s until a ping stays unanswered for ``timeout`` s: then
    ``True`` (the peer is lost). ``False`` when the connection closes first.

    Time is counted in steps of ``_HEARTBEAT_STEP_S``; a step that took much longer (this
    event loop was blocked) counts as one, and steps count only while ``counting()`` holds
    (the services count only while a connection has calls running)."""
    loop = asyncio.get_running_loop()
    while True:
        await asyncio.sleep(interval)
        try:
            pong = await ws.ping()
        except ConnectionClosed:
            return False
        waited = 0.0
        while not pong.done():
            t = loop.time()
            await asyncio.wait({pong}, timeout=_HEARTBEAT_STEP_S)
            waited = waited + min(loop.time() - t, 2 * _HEARTBEAT_STEP_S) if counting() else 0.0
            if waited >= timeout and not pong.done():
                return True
        if not pong.cancelled() and pong.exception() is not None:
            return False


class ServiceError(Exception):
    """A call that failed: the service's error, or ``timeout`` / ``disconnected`` from the client."""

    def __init__(self, code: str, message: str, service: str = "", method: str = ""):
        super().__init__(f"{service}.{method}: {code}: {message}" if service else f"{code}: {message}")
        self.code = code
        self.message = message
        self.service = service
        self.method = method


class ServiceTimeout(ServiceError):
    """A call that got no response within its timeout (code ``timeout``)."""


@dataclass
class _Pending:
    future: asyncio.Future
    service: str
    method: str
    on_progress: ProgressCallback | None


class ServiceClient:
    """One WebSocket connection to a service endpoint, with many calls in flight.

    Create with :meth:`connect`. Counters for diagnostics: ``malformed_frames``
    (frames from the server that were not valid protocol messages), ``late_responses``
    (answers to calls that had already timed out), ``unmatched_responses`` (answers
    to no known call, e.g. duplicates).
    """

    def __init__(self, ws: ClientConnection, url: str, *,
                 heartbeat_s: float | None = HEARTBEAT_INTERVAL_S,
                 heartbeat_timeout_s: float = HEARTBEAT_TIMEOUT_S):
        self._ws = ws
        self.url = url
        self._pending: dict[str, _Pending] = {}
        self._timed_out: OrderedDict[str, None] = OrderedDict()
        self._ids = itertools.count(1)
        self._prefix = secrets.token_hex(4)
        self._closed_error: ServiceError | None = None
        self._tasks: set[asyncio.Task] = set()
        self._listeners: list[EventCallback] = []
        self.malformed_frames = 0
        self.late_responses = 0
        self.unmatched_responses = 0
        self._reader = asyncio.create_task(self._read_loop(), name=f"rpc-reader {url}")
        self._heartbeat: asyncio.Task | None = None
        if heartbeat_s:
            self._heartbeat = asyncio.create_task(
                self._beat(heartbeat_s, heartbeat_timeout_s), name=f"rpc-heartbeat {url}")

    @classmethod
    async def connect(cls, url: str, *, open_timeout_s: float = 5.0,
                      heartbeat_s: float | None = HEARTBEAT_INTERVAL_S,
                      heartbeat_timeout_s: float = HEARTBEAT_TIMEOUT_S) -> ServiceClient:
        """Open a connection to the service endpoint ``url`` (``ws://host:port``).

        ``heartbeat_s``: seconds between pings (None: no heartbeat); a ping not answered
        within ``heartbeat_timeout_s`` fails every call in flight with ``disconnected``.
        """
        try:
            ws = await connect(
                url,
                subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                max_size=MAX_FRAME_BYTES * 4,
                open_timeout=open_timeout_s,
                ping_interval=None,
                compression=None,
            )
        except (TimeoutError, OSError, ConnectionClosed) as e:
            raise ServiceError("disconnected", f"cannot connect to {url}: {e}") from None
        except Exception as e:  # handshake refused, bad URL…
            raise ServiceError("disconnected", f"cannot connect to {url}: {e}") from None
        return cls(ws, url, heartbeat_s=heartbeat_s, heartbeat_timeout_s=heartbeat_timeout_s)

    @property
    def connected(self) -> bool:
        """False once the connection is lost or closed."""
        return self._closed_error is None

    @property
    def in_flight(self) -> int:
        """Number of calls waiting for their response."""
        return len(self._pending)

    async def call(
        self,
        service: str,
        method: str,
        params: dict[str, Any] | None = None,
        timeout_s: float = 10.0,
        on_progress: ProgressCallback | None = None,
    ) -> dict[str, Any]:
        """Call ``service.method(params)`` and return its result.

        Raises :class:`ServiceTimeout` when no response comes within ``timeout_s``
        seconds (a later answer is dropped), :class:`ServiceError` with the service's
        error code, or with code ``disconnected`` when the connection is or gets lost.
        ``on_progress`` is called with each progress notification's data (if it returns
        an awaitable, that is scheduled as a task).
        """
        if self._closed_error is not None:
            raise ServiceError(
                "disconnected", self._closed_error.message, service, method
            )
        rid = f"{self._prefix}-{next(self._ids)}"
        req = Request(id=rid, service=service, method=method, params=params or {})
        fut: asyncio.Future = asyncio.get_running_loop().create_future()
        self._pending[rid] = _Pending(fut, service, method, on_progress)
        try:
            try:
                await self._ws.send(dumps(req))
            except ConnectionClosed as e:
                self._fail_all(f"connection to {self.url} lost: {e}")
            except (TypeError, ValueError) as e:
                raise ServiceError("bad_params", f"params are not JSON: {e}", service, method) from None
            try:
                return await asyncio.wait_for(asyncio.shield(fut), timeout_s)
            except TimeoutError:
                self._timed_out[rid] = None
                while len(self._timed_out) > 1000:
                    self._timed_out.popitem(last=False)
                raise ServiceTimeout(
                    "timeout", f"no response within {timeout_s:g} s", service, method
                ) from None
        finally:
            self._pending.pop(rid, None)
            if not fut.done():
                fut.cancel()

    def listen(self, callback: EventCallback) -> Callable[[], None]:
        """Call ``callback(event)`` for every :class:`~interpreter.protocol.Event` the server
        sends (a protective stop…); returns the function that stops listening."""
        self._listeners.append(callback)

        def remove() -> None:
            if callback in self._listeners:
                self._listeners.remove(callback)

        return remove

    async def close(self) -> None:
        """Close the connection; calls still in flight fail with ``disconnected``."""
        self._stop_heartbeat()
        try:
            await self._ws.close()
        finally:
            try:
                await asyncio.wait_for(self._reader, 5.0)
            except (TimeoutError, asyncio.CancelledError):
                self._reader.cancel()
            self._fail_all("connection closed by the client")
            if self._heartbeat is not None:
                await asyncio.gather(self._heartbeat, return_exceptions=True)

    # ------------------------------------------------------------------ internals

    async def _read_loop(self) -> None:
        reason = "connection closed"
        try:
            async for text in self._ws:
                self._handle(text)
        except ConnectionClosed as e:
            reason = f"connection to {self.url} lost: {e}"
        except Exception as e:  # noqa: BLE001 — the reader must end cleanly whatever happens
            log.exception("service client reader for %s failed", self.url)
            reason = f"reader failed: {e}"
        else:
            reason = f"connection to {self.url} closed by the server"
        self._stop_heartbeat()
        self._fail_all(reason)

    def _stop_heartbeat(self) -> None:
        hb = self._heartbeat
        if hb is not None and not hb.done() and hb is not asyncio.current_task():
            hb.cancel()

    async def _beat(self, interval: float, timeout: float) -> None:
        """Ping every ``interval`` s; no pong within ``timeout`` s: the connection is lost."""
        if await heartbeat(self._ws, interval, timeout):
            self._fail_all(f"connection to {self.url} lost: no answer to the heartbeat "
                           f"within {timeout:g} s")
            self._ws.transport.abort()

    def _handle(self, text: str | bytes) -> None:
        try:
            frame = parse_server_frame(text)
        except FrameError as e:
            self.malformed_frames += 1
            log.warning("malformed frame from %s dropped: %s", self.url, e)
            return
        if isinstance(frame, Event):
            for cb in list(self._listeners):
                try:
                    cb(frame)
                except Exception:  # noqa: BLE001 — a listener bug must not kill the reader
                    log.exception("event listener for %s failed", self.url)
            return
        rid = frame.id
        pending = self._pending.get(rid) if rid is not None else None
        if pending is None or pending.future.done():
            if rid in self._timed_out and isinstance(frame, Progress):
                log.debug("progress for timed-out call %s from %s dropped", rid, self.url)
            elif rid in self._timed_out:
                self.late_responses += 1
                log.warning("late response for timed-out call %s from %s dropped", rid, self.url)
            elif isinstance(frame, Progress) or rid is not None:
                self.unmatched_responses += 1
                log.info("frame for no pending call (%s) from %s ignored", rid, self.url)
            else:
                self.unmatched_responses += 1
                log.warning("error without request id from %s: %s", self.url,
                            frame.error.message if frame.error else frame)
            return
        if isinstance(frame, Progress):
            if pending.on_progress is not None:
                try:
                    out = pending.on_progress(frame.progress)
                    if inspect.isawaitable(out):
                        task = asyncio.ensure_future(out)
                        self._tasks.add(task)
                        task.add_done_callback(self._tasks.discard)
                except Exception:  # noqa: BLE001 — a callback bug must not kill the reader
                    log.exception("progress callback of %s.%s failed", pending.service, pending.method)
            return
        if frame.error is not None:
            pending.future.set_exception(
                ServiceError(frame.error.code, frame.error.message, pending.service, pending.method)
            )
        else:
            pending.future.set_result(frame.result)

    def _fail_all(self, reason: str) -> None:
        if self._closed_error is None:
            self._closed_error = ServiceError("disconnected", reason)
        for p in list(self._pending.values()):
            if not p.future.done():
                p.future.set_exception(ServiceError("disconnected", reason, p.service, p.method))
                # the exception is retrieved by the waiting call; mark it for the loop too
                p.future.exception()


class ServiceRegistry:
    """The services of a cell by id: ``srv_id → (client, service name on that endpoint)``."""

    def __init__(self, routes: dict[str, tuple[ServiceClient, str]] | None = None):
        self._routes: dict[str, tuple[ServiceClient, str]] = dict(routes or {})

    @classmethod
    async def connect(cls, endpoints: dict[str, str]) -> ServiceRegistry:
        """Connect to ``{srv_id: url}``; ids sharing a URL share one connection."""
        clients: dict[str, ServiceClient] = {}
        reg = cls()
        try:
            for srv_id, url in endpoints.items():
                if url not in clients:
                    clients[url] = await ServiceClient.connect(url)
                reg.add(srv_id, clients[url])
        except BaseException:
            await reg.close()
            raise
        return reg

    def add(self, srv_id: str, client: ServiceClient, service: str | None = None) -> None:
        """Route ``srv_id`` to ``client`` (as service ``service``, default ``srv_id``)."""
        self._routes[srv_id] = (client, service or srv_id)

    def ids(self) -> list[str]:
        """The registered service ids, sorted."""
        return sorted(self._routes)

    def client(self, srv_id: str) -> ServiceClient:
        """The client that carries ``srv_id``."""
        return self._routes[srv_id][0]

    async def call(
        self,
        srv_id: str,
        method: str,
        params: dict[str, Any] | None = None,
        timeout_s: float = 10.0,
        on_progress: ProgressCallback | None = None,
    ) -> dict[str, Any]:
        """Call ``method`` of the service ``srv_id``; errors as :meth:`ServiceClient.call`."""
        route = self._routes.get(srv_id)
        if route is None:
            raise ServiceError(
                "unknown_service",
                f"no service {srv_id!r} is registered (known: {', '.join(self.ids()) or 'none'})",
                srv_id, method,
            )
        client, service = route
        return await client.call(service, method, params, timeout_s, on_progress)

    def listen(self, callback: EventCallback) -> Callable[[], None]:
        """Listen to the events of every connection (see :meth:`ServiceClient.listen`)."""
        removers = []
        seen: set[int] = set()
        for client, _ in self._routes.values():
            if id(client) not in seen:
                seen.add(id(client))
                removers.append(client.listen(callback))

        def remove() -> None:
            for r in removers:
                r()

        return remove

    async def close(self) -> None:
        """Close every connection."""
        seen: set[int] = set()
        for client, _ in list(self._routes.values()):
            if id(client) in seen:
                continue
            seen.add(id(client))
            await client.close()
