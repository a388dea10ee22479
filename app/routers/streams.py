"""One way to stream a kept event log over a WebSocket (runs and campaigns).

A client gets every kept event with ``seq > since`` (0: from the start), then the live
ones, then the end message; a client that reconnects passes the last ``seq`` it got. When
the client lags and its queue drops events, the missing ones are sent again from the log.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any, Protocol

from fastapi import WebSocket, WebSocketDisconnect

from interpreter.events import EventQueue

#: Bound of each listener's queue of live events.
LISTENER_QUEUE = 2000
#: Events read from the log per page while catching up.
CATCH_UP_PAGE = 1000
#: Close code for a stream of a resource this server does not know (after the handshake, so
#: a browser sees it: a refused handshake is 403, which is how a foreign origin is refused).
UNKNOWN_CLOSE = 4404


class Streamed(Protocol):
    """What a streamed resource has: its kept log, its live listeners, whether it ended."""

    log: Any
    listeners: set[EventQueue]
    ended: asyncio.Event


async def refuse_unknown(ws: WebSocket, what: str) -> None:
    """Accept, then close with :data:`UNKNOWN_CLOSE` and a reason naming ``what``."""
    await ws.accept()
    await ws.close(code=UNKNOWN_CLOSE, reason=f"unknown {what}"[:120])


async def stream(ws: WebSocket, m: Streamed, since: int, hello: dict,
                 end: Callable[[], dict]) -> None:
    """Send ``hello``, the kept events after ``since``, the live ones, then ``end()``."""
    await ws.accept()
    q = EventQueue(LISTENER_QUEUE)
    m.listeners.add(q)
    sent = max(0, since)

    async def catch_up() -> None:
        """Send what the log has after ``sent`` (every event the queue had, and more)."""
        nonlocal sent
        while page := m.log.page(sent, CATCH_UP_PAGE):
            for d in page:
                await ws.send_json(d)
            sent = max(sent, int(page[-1].get("seq") or sent))

    try:
        await ws.send_json(hello)
        ended = m.ended.is_set()
        # first from the log; again whenever the queue overflowed because this client lagged
        seen_drops = q.dropped
        await catch_up()
        if ended and q.empty():
            await ws.send_json(end())
            return
        while True:
            d = await q.get()
            while q.dropped != seen_drops:
                seen_drops = q.dropped
                await catch_up()
            if d.get("type") == "stream_end":
                await catch_up()
                await ws.send_json(d)
                return
            seq = d.get("seq")
            if isinstance(seq, int) and seq <= sent:
                continue
            await ws.send_json(d)
            if isinstance(seq, int):
                sent = seq
    except WebSocketDisconnect:
        pass
    finally:
        m.listeners.discard(q)
        with contextlib.suppress(Exception):
            await ws.close()
