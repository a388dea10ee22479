// The event stream of the run shown (useEventStream); once it has ended, what the server says
// of the run (its result, its error) is read with GET /api/runs/{id}.
import { type Dispatch } from "react";
import { api, ApiError } from "../api";
import type { RunAction, RunMessage } from "../state/run";
import { useEventStream } from "./useEventStream";

/** Events are applied in batches, at most this often (ms), however fast they come. */
const BATCH_MS = 100;

export function useRunStream(
  runId: string | null,
  dispatch: Dispatch<RunAction>,
  opts: { onBatch?: (events: RunMessage[]) => void; onRefused?: (why: string) => void },
): void {
  useEventStream<RunMessage>(runId ? `runs/${runId}` : null, BATCH_MS, {
    onEvents: (events) => {
      dispatch({ type: "events", events });
      opts.onBatch?.(events);
    },
    onEnded: (alive) => {
      if (!runId) return;
      api
        .run(runId)
        .then((info) => alive() && dispatch({ type: "info", info }))
        .catch((e: ApiError) => {
          if (alive() && e.status === 404) dispatch({ type: "lost", message: `the server no longer knows run ${runId}` });
        });
    },
    onReconnecting: () => dispatch({ type: "link", link: "reconnecting" }),
    onRefused: opts.onRefused,
  });
}
