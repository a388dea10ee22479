"""One WebSocket endpoint hosting several services, routed by the request's ``service``.

Every request is handled in its own task, so a slow call (a trajectory) never
blocks a quick one (``get_joints``) on the same connection. A bad frame is
answered with an error and the connection goes on.

The server watches every connection with its own heartbeat (a ping every
:data:`HEARTBEAT_INTERVAL_S`): a connection whose peer stays silent for
:data:`HEARTBEAT_TIMEOUT_S` is dropped and its calls are cancelled — the robot stops
where it is — within 0.5 s of the silence starting, as when the connection closes.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
from dataclasses import dataclass, field

from pydantic import ValidationError
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from app.sim.scene import Scene
from app.sim.services import Refused, Service, build_services
from app.sim.world import World
from interpreter.protocol import (
    MAX_FRAME_BYTES,
    SUBPROTOCOL,
    Event,
    FrameError,
    Progress,
    Request,
    Response,
    dumps,
    error_response,
    parse_request,
)
from interpreter.rpc import ServiceRegistry, heartbeat
from planner.cell import Cell
from planner.robot import Robot

log = logging.getLogger(__name__)

MAX_IN_FLIGHT = 1024
"""Most calls one connection may have running at once; more are refused."""

HEARTBEAT_INTERVAL_S = 0.1
"""Seconds between the server's pings on each connection."""

DEFAULT_HEARTBEAT_TIMEOUT_S = 0.3
"""A ping not answered within this many seconds, while the connection has calls running: the
connection is lost, its calls cancelled (the robot stops).

A silence is thus noticed within ``HEARTBEAT_INTERVAL_S + HEARTBEAT_TIMEOUT_S`` (+ one
50 ms step) = 0.45 s. Time the event loop was blocked is not counted (as the client does).
A silent peer with nothing running is kept: it moves nothing, and a client whose own event
loop is busy for a moment (loading a robot) must not lose its connection for it."""


def _heartbeat_timeout() -> float:
    """``KILOBOT_HEARTBEAT_TIMEOUT_S`` (seconds) if set, else the default. Raising it trades
    the 0.5 s stop on a lost connection for tolerance of a controller on an overloaded machine
    (the test suite does, except where it tests this rule)."""
    try:
        return float(os.environ.get("KILOBOT_HEARTBEAT_TIMEOUT_S", DEFAULT_HEARTBEAT_TIMEOUT_S))
    except ValueError:
        return DEFAULT_HEARTBEAT_TIMEOUT_S


HEARTBEAT_TIMEOUT_S = _heartbeat_timeout()
"""The timeout in force (see :data:`DEFAULT_HEARTBEAT_TIMEOUT_S`)."""



def _forget(tasks: dict[str, asyncio.Task], rid: str, _task: asyncio.Task) -> None:
    """Done callback of a call's task: it leaves the connection's calls in flight."""
    tasks.pop(rid, None)


def _params_message(err: ValidationError) -> str:
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        parts.append(f"params.{loc}: {e['msg']}")
    return "; ".join(parts)


class ServiceHost:
    """Serves a set of services (by id) over the protocol on one WebSocket endpoint."""

    def __init__(self, services: dict[str, Service]):
        self.services = services
        self.connections: set[ServerConnection] = set()
        self.bad_frames = 0
        #: Connections dropped because their peer fell silent (the server's heartbeat).
        self.heartbeat_losses = 0
        self._senders: dict[ServerConnection, object] = {}
        for svc in services.values():
            svc.announce = self.broadcast

    async def broadcast(self, event: Event) -> None:
        """Send ``event`` to every open connection (before any answer sent after it)."""
        for ws, send in list(self._senders.items()):
            try:
                await asyncio.wait_for(send(event), 1.0)  # type: ignore[operator]
            except (ConnectionClosed, TimeoutError):
                log.info("event %s not delivered to %s", event.event, ws.remote_address)

    async def handle(self, ws: ServerConnection) -> None:
        """Serve one connection until it closes; its calls still running are cancelled."""
        self.connections.add(ws)
        tasks: dict[str, asyncio.Task] = {}
        lock = asyncio.Lock()

        async def send(frame) -> None:
            text = dumps(frame)
            async with lock:
                await ws.send(text)

        self._senders[ws] = send
        watch = asyncio.create_task(self._watch(ws, tasks), name="sim-heartbeat")
        try:
            async for text in ws:
                try:
                    req = parse_request(text)
                except FrameError as e:
                    self.bad_frames += 1
                    await send(error_response(e.request_id, "bad_message", str(e)))
                    continue
                if len(tasks) >= MAX_IN_FLIGHT:
                    await send(error_response(
                        req.id, "refused", f"more than {MAX_IN_FLIGHT} calls in flight on this connection"))
                    continue
                if req.id in tasks:
                    await send(error_response(req.id, "bad_message", f"id {req.id!r} is already in flight"))
                    continue
                task = asyncio.create_task(self._call(req, send), name=f"{req.service}.{req.method}")
                tasks[req.id] = task
                task.add_done_callback(functools.partial(_forget, tasks, req.id))
        except ConnectionClosed:
            pass
        finally:
            watch.cancel()
            self._senders.pop(ws, None)
            self.connections.discard(ws)
            for t in list(tasks.values()):
                t.cancel()
            if tasks:
                await asyncio.gather(*tasks.values(), return_exceptions=True)

    async def _watch(self, ws: ServerConnection, tasks: dict[str, asyncio.Task]) -> None:
        """Ping the peer; no pong in time while it has calls running: cancel them, drop it.
        A silent peer with nothing running moves nothing and is kept."""
        if await heartbeat(ws, HEARTBEAT_INTERVAL_S, HEARTBEAT_TIMEOUT_S, lambda: bool(tasks)):
            self.heartbeat_losses += 1
            log.warning("connection from %s silent for %g s: its %d calls are cancelled",
                        ws.remote_address, HEARTBEAT_TIMEOUT_S, len(tasks))
            for task in list(tasks.values()):
                task.cancel()
            ws.transport.abort()

    async def _call(self, req: Request, send) -> None:
        resp = await self.dispatch(req, send)
        try:
            await send(resp)
        except ConnectionClosed:
            log.info("%s.%s (%s): connection closed before the answer", req.service, req.method, req.id)
        except ValueError as e:  # result not serialisable as JSON (NaN…): a bug of the service
            log.exception("%s.%s: bad result", req.service, req.method)
            await send(error_response(req.id, "internal", f"result not serialisable: {e}"))

    async def dispatch(self, req: Request, send) -> Response:
        """Run one request and return its response (errors included)."""
        svc = self.services.get(req.service)
        if svc is None:
            return error_response(
                req.id, "unknown_service",
                f"no service {req.service!r} here (services: {', '.join(sorted(self.services))})",
            )
        methods = svc.methods()
        spec = methods.get(req.method)
        if spec is None:
            return error_response(
                req.id, "unknown_method",
                f"service {req.service!r} has no method {req.method!r} "
                f"(methods: {', '.join(sorted(methods))})",
            )
        try:
            params = spec.params.model_validate(req.params)
        except ValidationError as e:
            return error_response(req.id, "bad_params", f"{req.service}.{req.method}: {_params_message(e)}")

        async def progress(data: dict) -> None:
            try:
                await send(Progress(id=req.id, progress=data))
            except ConnectionClosed:
                pass

        try:
            result = await spec.handler(params, progress)
        except Refused as e:
            return error_response(req.id, "refused", f"{req.service}.{req.method}: {e}")
        except asyncio.CancelledError:
            raise
        except Exception as e:  # noqa: BLE001 — a service bug is answered, not fatal
            log.exception("%s.%s failed", req.service, req.method)
            return error_response(req.id, "internal", f"{req.service}.{req.method}: {type(e).__name__}: {e}")
        try:
            return Response(id=req.id, result=result)
        except ValidationError as e:  # a service returned something that is not an object
            log.error("%s.%s returned %r", req.service, req.method, type(result).__name__)
            return error_response(req.id, "internal", f"{req.service}.{req.method}: bad result: {e}")


def _select_subprotocol(connection, offered):
    """Select the protocol's subprotocol when offered; clients offering none are served too."""
    return SUBPROTOCOL if SUBPROTOCOL in offered else None


@dataclass
class SimHandle:
    """A running simulation: its URL, the in-process world and the services."""

    url: str
    world: World
    services: dict[str, Service]
    host: ServiceHost
    server: Server
    _registries: list[ServiceRegistry] = field(default_factory=list)

    @property
    def port(self) -> int:
        """The TCP port the services listen on."""
        return int(self.url.rsplit(":", 1)[1])

    def service_ids(self) -> list[str]:
        """Ids of the served services, sorted."""
        return sorted(self.services)

    async def registry(self) -> ServiceRegistry:
        """A connected registry with every service of the cell (one shared connection)."""
        reg = await ServiceRegistry.connect({sid: self.url for sid in self.service_ids()})
        self._registries.append(reg)
        return reg

    async def stop(self) -> None:
        """Put the devices in their safe state, close every connection and the server."""
        for svc in self.services.values():
            await svc.shutdown()
        for reg in self._registries:
            await reg.close()
        self.server.close()
        await self.server.wait_closed()


async def start_sim(
    cell: Cell,
    scene: Scene | None = None,
    *,
    seed: int | None = None,
    time_scale: float = 1.0,
    host: str = "127.0.0.1",
    port: int = 0,
    robot: Robot | None = None,
) -> SimHandle:
    """Start the simulated services of ``cell`` (with ``scene``'s objects) on ``host:port``.

    ``seed`` overrides the scene's seed; ``time_scale`` multiplies every duration
    (0: motions are instantaneous). ``port=0`` picks a free port (see ``.url``).
    ``robot`` is the cell's :class:`planner.robot.Robot` if already loaded.
    """
    if not time_scale >= 0:
        raise ValueError("time_scale must be >= 0")
    # Loading the robot and laying out the scene is CPU work: off the event loop, which
    # serves every other run's services (and, in the server, every request) meanwhile.
    world = await asyncio.to_thread(World, cell, scene, seed=seed, robot=robot)
    services = build_services(world, time_scale)
    svc_host = ServiceHost(services)
    server = await serve(
        svc_host.handle, host, port,
        select_subprotocol=_select_subprotocol,
        # browsers always send Origin, programs do not: refuse web pages (cross-site
        # WebSocket hijacking of a loopback robot); the browser reaches services via app/
        origins=[None],
        max_size=MAX_FRAME_BYTES * 4,  # frames over MAX_FRAME_BYTES are answered with an error
        ping_interval=None,
        compression=None,
    )
    sock = next(iter(server.sockets))
    bound_port = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    return SimHandle(f"ws://{shown}:{bound_port}", world, services, svc_host, server)
