// The event stream of the campaign the Validate panel follows (useEventStream); once it has
// ended, the campaign's state (with its report) is read with GET /api/campaigns/{id}.
import { type Dispatch } from "react";
import { api, ApiError } from "../api";
import type { CampaignMessage, HelloMessage } from "../generated/api";
import type { CampaignAction } from "../state/campaign";
import { useEventStream } from "./useEventStream";

/** Events are applied in batches, at most this often (ms), however fast they come. */
const BATCH_MS = 150;

export function useCampaign(campaignId: string | null, dispatch: Dispatch<CampaignAction>, onRefused?: (why: string) => void): void {
  useEventStream<CampaignMessage | HelloMessage>(campaignId ? `campaigns/${campaignId}` : null, BATCH_MS, {
    onEvents: (events) => dispatch({ type: "events", events }),
    onEnded: (alive) => {
      if (!campaignId) return;
      api
        .campaign(campaignId)
        .then((info) => alive() && dispatch({ type: "info", info }))
        .catch((e: ApiError) => {
          if (alive() && e.status === 404) dispatch({ type: "lost", message: `the server no longer knows campaign ${campaignId}` });
        });
    },
    onRefused,
  });
}
