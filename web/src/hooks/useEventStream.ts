// One way to follow a server resource's event stream (a run, a campaign): a WebSocket opened
// while there is a resource, closed when it goes.
//
// A stream that drops before its end is opened again with `?since=<last seq>` (the server
// replays what was missed); once it has ended (or the server does not know the resource,
// close code 4404), `onEnded` reads what the server says of it. Events are handed over in
// batches, at most every `batchMs`, however fast they come.
import { useEffect, useRef } from "react";
import { checkProtocol, wsUrl } from "../api";
import type { HelloMessage } from "../generated/api";

/** Waits before opening a dropped stream again (ms), longer after each failed attempt. */
const RETRY_MS = [200, 500, 1000, 2000, 4000];

export interface StreamHandlers<M> {
  /** A batch of messages, in order. */
  onEvents: (events: M[]) => void;
  /** The stream ended: read the resource's state; `alive()` is false once the stream is gone. */
  onEnded: (alive: () => boolean) => void;
  /** The stream dropped before its end and is opened again. */
  onReconnecting?: () => void;
  /** The server speaks another protocol: the stream is closed for good. */
  onRefused?: (why: string) => void;
}

/** Follow `api/<path>/events` (`path`: e.g. `runs/<id>`; null: nothing to follow). */
export function useEventStream<M extends { type: string }>(path: string | null, batchMs: number, handlers: StreamHandlers<M>): void {
  const ref = useRef(handlers);
  ref.current = handlers;
  useEffect(() => {
    if (!path) return;
    let closed = false;
    let ws: WebSocket | null = null;
    let since = 0;
    let ended = false;
    let attempt = 0;
    let retry: ReturnType<typeof setTimeout> | undefined;
    let flushTimer: ReturnType<typeof setTimeout> | undefined;
    let pending: M[] = [];
    const alive = () => !closed;

    const flush = () => {
      flushTimer = undefined;
      const batch = pending;
      pending = [];
      if (batch.length && !closed) ref.current.onEvents(batch);
    };
    const connect = () => {
      const sock = new WebSocket(wsUrl(`api/${path}/events?since=${since}`));
      ws = sock;
      sock.onmessage = (m) => {
        const ev = JSON.parse(m.data as string) as M | HelloMessage;
        if (ev.type === "hello") {
          const refused = checkProtocol((ev as HelloMessage).protocol);
          if (refused) {
            closed = true;
            ref.current.onRefused?.(refused);
            sock.close();
            return;
          }
          attempt = 0;
        }
        const seq = (ev as { seq?: unknown }).seq;
        if (typeof seq === "number") since = Math.max(since, seq);
        if (ev.type === "stream_end") ended = true;
        pending.push(ev as M);
        if (flushTimer === undefined) flushTimer = setTimeout(flush, batchMs);
      };
      sock.onclose = (e) => {
        if (ws !== sock || closed) return;
        clearTimeout(flushTimer);
        flush();
        if (ended || e.code === 4404) {
          ref.current.onEnded(alive);
          return;
        }
        // Dropped before the end: open it again, resuming after the last event received.
        ref.current.onReconnecting?.();
        retry = setTimeout(connect, RETRY_MS[Math.min(attempt++, RETRY_MS.length - 1)]);
      };
    };
    connect();
    return () => {
      closed = true;
      clearTimeout(retry);
      clearTimeout(flushTimer);
      ws?.close();
    };
  }, [path, batchMs]);
}
