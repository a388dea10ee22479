"""Waiting in tests for a condition that has no event to wait on (not a test module).

Wait on the event where one exists (an ``asyncio.Event`` set by a callback, a queue's
next item, a log record, a WebSocket message). These poll a condition instead, for the
few states nothing announces; the deadline is only a safety net, generous enough that a
busy machine never reaches it, and reaching it fails naming what did not happen.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

#: Seconds a condition gets before the test fails: a safety net, never a measure.
SAFETY_S = 60.0


async def until(cond: Callable[[], object], what: str, timeout_s: float = SAFETY_S) -> None:
    """Return once ``cond()`` is true (checked every 10 ms); fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:.0f} s: {what}")
        await asyncio.sleep(0.01)


def until_sync(cond: Callable[[], object], what: str, timeout_s: float = SAFETY_S,
               every_s: float = 0.02) -> None:
    """:func:`until` for a test without an event loop (checked every ``every_s``)."""
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:.0f} s: {what}")
        time.sleep(every_s)


def _field(ev: object, name: str) -> object:
    return ev.get(name) if isinstance(ev, dict) else getattr(ev, name, None)


async def next_event(q: asyncio.Queue, kind: str, node: str | None = None, *,
                     where: Callable[[object], bool] | None = None, seen: list | None = None,
                     timeout_s: float = SAFETY_S) -> object:
    """The next event of type ``kind`` (at ``node``, and for which ``where(event)`` is true)
    from a run's event queue (events or dicts); events taken before it are passed over.

    Every event taken is appended to ``seen`` (as a dict) when given, so that a test can
    still check the whole stream. Fails when the run ends first (``run_ended``, or the
    queue's closing ``None``) or after ``timeout_s`` (a safety net).
    """
    async def get() -> object:
        while True:
            ev = await q.get()
            assert ev is not None, f"the run's events ended before a {kind} event"
            if seen is not None:
                seen.append(ev.model_dump(mode="json") if hasattr(ev, "model_dump") else dict(ev))
            if (_field(ev, "type") == kind and (node is None or _field(ev, "node") == node)
                    and (where is None or where(ev))):
                return ev
            assert _field(ev, "type") != "run_ended", f"the run ended before a {kind} event: {ev}"

    try:
        return await asyncio.wait_for(get(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"no {kind} event{f' at {node}' if node else ''} "
                             f"in {timeout_s:.0f} s") from None
