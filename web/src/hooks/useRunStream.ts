// The event stream of the run shown: a WebSocket opened while there is a run, closed when it goes.
//
// A stream that drops before the run's end is opened again with `?since=<last seq>` (the
// server replays what was missed); once it has ended, what the server says of the run (its
// result, its error) is read with GET /api/runs/{id}.
import { useEffect, useRef, type Dispatch } from "react";
import { api, ApiError, checkProtocol, wsUrl } from "../api";
import type { RunAction, RunMessage } from "../state/run";

/** Events are applied in batches, at most this often (ms), however fast they come. */
const BATCH_MS = 100;
/** Waits before opening a dropped stream again (ms), longer after each failed attempt. */
const RETRY_MS = [200, 500, 1000, 2000, 4000];

export function useRunStream(
  runId: string | null,
  dispatch: Dispatch<RunAction>,
  opts: { onBatch?: (events: RunMessage[]) => void; onRefused?: (why: string) => void },
): void {
  const optsRef = useRef(opts);
  optsRef.current = opts;
  useEffect(() => {
    if (!runId) return;
    let closed = false;
    let ws: WebSocket | null = null;
    let since = 0;
    let ended = false;
    let attempt = 0;
    let retry: ReturnType<typeof setTimeout> | undefined;
    let flushTimer: ReturnType<typeof setTimeout> | undefined;
    let pending: RunMessage[] = [];

    const flush = () => {
      flushTimer = undefined;
      const batch = pending;
      pending = [];
      if (!batch.length || closed) return;
      dispatch({ type: "events", events: batch });
      optsRef.current.onBatch?.(batch);
    };
    const readInfo = () =>
      api
        .run(runId)
        .then((info) => !closed && dispatch({ type: "info", info }))
        .catch((e: ApiError) => {
          if (!closed && e.status === 404) dispatch({ type: "lost", message: `the server no longer knows run ${runId}` });
        });

    const connect = () => {
      const sock = new WebSocket(wsUrl(`api/runs/${runId}/events?since=${since}`));
      ws = sock;
      sock.onmessage = (m) => {
        const ev = JSON.parse(m.data as string) as RunMessage;
        if (ev.type === "hello") {
          const refused = checkProtocol(ev.protocol);
          if (refused) {
            closed = true;
            optsRef.current.onRefused?.(refused);
            sock.close();
            return;
          }
          attempt = 0;
        }
        if ("seq" in ev && typeof ev.seq === "number") since = Math.max(since, ev.seq);
        if (ev.type === "stream_end") ended = true;
        pending.push(ev);
        if (flushTimer === undefined) flushTimer = setTimeout(flush, BATCH_MS);
      };
      sock.onclose = (e) => {
        if (ws !== sock || closed) return;
        clearTimeout(flushTimer);
        flush();
        if (ended || e.code === 4404) {
          void readInfo();
          return;
        }
        // Dropped before the end: open it again, resuming after the last event received.
        dispatch({ type: "link", link: "reconnecting" });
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
  }, [runId, dispatch]);
}
