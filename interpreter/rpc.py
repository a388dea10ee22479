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
    FrameError,
    Progress,
    Request,
    dumps,
    parse_server_frame,
)

log = logging.getLogger(__name__)

ProgressCallback = Callable[[dict[str, Any]], Any]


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

    def __init__(self, ws: ClientConnection, url: str):
        self._ws = ws
        self.url = url
        self._pending: dict[str, _Pending] = {}
        self._timed_out: OrderedDict[str, None] = OrderedDict()
        self._ids = itertools.count(1)
        self._prefix = secrets.token_hex(4)
        self._closed_error: ServiceError | None = None
        self._tasks: set[asyncio.Task] = set()
        self.malformed_frames = 0
        self.late_responses = 0
        self.unmatched_responses = 0
        self._reader = asyncio.create_task(self._read_loop(), name=f"rpc-reader {url}")

    @classmethod
    async def connect(cls, url: str, *, open_timeout_s: float = 5.0) -> ServiceClient:
        """Open a connection to the service endpoint ``url`` (``ws://host:port``)."""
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
        return cls(ws, url)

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

    async def close(self) -> None:
        """Close the connection; calls still in flight fail with ``disconnected``."""
        try:
            await self._ws.close()
        finally:
            try:
                await asyncio.wait_for(self._reader, 5.0)
            except (TimeoutError, asyncio.CancelledError):
                self._reader.cancel()
            self._fail_all("connection closed by the client")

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
        self._fail_all(reason)

    def _handle(self, text: str | bytes) -> None:
        try:
            frame = parse_server_frame(text)
        except FrameError as e:
            self.malformed_frames += 1
            log.warning("malformed frame from %s dropped: %s", self.url, e)
            return
        rid = frame.id
        pending = self._pending.get(rid) if rid is not None else None
        if pending is None or pending.future.done():
            if rid in self._timed_out:
                self.late_responses += 1
                log.warning("late %s for timed-out call %s from %s dropped",
                            "progress" if isinstance(frame, Progress) else "response", rid, self.url)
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

    async def close(self) -> None:
        """Close every connection."""
        seen: set[int] = set()
        for client, _ in list(self._routes.values()):
            if id(client) in seen:
                continue
            seen.add(id(client))
            await client.close()
