// The event stream of the campaign the Validate panel follows: a WebSocket opened while
// there is a campaign, closed when it goes.
//
// A stream that drops before its end is opened again with `?since=<last seq>` (the server
// replays what was missed); once it has ended, the campaign's state (with its report) is
// read with GET /api/campaigns/{id}.
import { useEffect, type Dispatch } from "react";
import { api, ApiError, checkProtocol, wsUrl } from "../api";
import type { CampaignMessage, HelloMessage } from "../generated/api";
import type { CampaignAction } from "../state/campaign";

/** Events are applied in batches, at most this often (ms), however fast they come. */
const BATCH_MS = 150;
/** Waits before opening a dropped stream again (ms), longer after each failed attempt. */
const RETRY_MS = [200, 500, 1000, 2000, 4000];

export function useCampaign(campaignId: string | null, dispatch: Dispatch<CampaignAction>, onRefused?: (why: string) => void): void {
  useEffect(() => {
    if (!campaignId) return;
    let closed = false;
    let ws: WebSocket | null = null;
    let since = 0;
    let ended = false;
    let attempt = 0;
    let retry: ReturnType<typeof setTimeout> | undefined;
    let flushTimer: ReturnType<typeof setTimeout> | undefined;
    let pending: (CampaignMessage | HelloMessage)[] = [];

    const flush = () => {
      flushTimer = undefined;
      const batch = pending;
      pending = [];
      if (batch.length && !closed) dispatch({ type: "events", events: batch });
    };
    const readInfo = () =>
      api
        .campaign(campaignId)
        .then((info) => !closed && dispatch({ type: "info", info }))
        .catch((e: ApiError) => {
          if (!closed && e.status === 404) dispatch({ type: "lost", message: `the server no longer knows campaign ${campaignId}` });
        });

    const connect = () => {
      const sock = new WebSocket(wsUrl(`api/campaigns/${campaignId}/events?since=${since}`));
      ws = sock;
      sock.onmessage = (m) => {
        const ev = JSON.parse(m.data as string) as CampaignMessage | HelloMessage;
        if (ev.type === "hello") {
          const refused = checkProtocol(ev.protocol);
          if (refused) {
            closed = true;
            onRefused?.(refused);
            sock.close();
            return;
          }
          attempt = 0;
        }
        if ("seq" in ev) since = Math.max(since, ev.seq);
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
  }, [campaignId, dispatch, onRefused]);
}
