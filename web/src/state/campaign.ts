// The campaign the Validate panel follows: a reducer over its event stream and what the
// server says of it (docs/campaigns.md, "Over HTTP").
import { assertNever, type CampaignInfo, type CampaignMessage, type HelloMessage, type Json } from "../generated/api";

export type CampaignStatus = "idle" | "starting" | CampaignInfo["status"];

/** A run that did not succeed, as its `run_finished` event tells it. */
export interface FailedRun {
  index: number;
  seed: number;
  status: string;
  code: string;
  routine: string | null;
  node: string | null;
  message: string;
  /** The run's scene in the server's workspace (null: not written). */
  sceneName: string | null;
  replay: string | null;
}

/** Failed runs of one node and reason. */
export interface FailureGroup {
  /** `routine/node`, or `(run)` / `(end)` when no node is named. */
  where: string;
  code: string;
  count: number;
  /** Indices of its runs, in order. */
  runs: number[];
}

export interface CampaignState {
  id: string | null;
  status: CampaignStatus;
  name: string;
  program: string;
  total: number;
  done: number;
  succeeded: number;
  failed: number;
  etaS: number | null;
  elapsedS: number;
  /** Highest event `seq` applied: a stream opened again resumes after it. */
  seq: number;
  /** Failed runs, by index (the first MAX_FAILED kept). */
  failures: FailedRun[];
  /** Failures by node and reason, largest first: counted live, then the report's. */
  groups: FailureGroup[];
  headline: string | null;
  error: string | null;
  report: Record<string, Json> | null;
  /** Whether the event stream has ended (the state is then read once more). */
  streamEnded: boolean;
}

export type CampaignAction =
  | { type: "starting" }
  | { type: "started"; info: CampaignInfo }
  | { type: "start_failed"; message: string }
  | { type: "events"; events: (CampaignMessage | HelloMessage)[] }
  /** What the server says of the campaign (GET /api/campaigns/{id}). */
  | { type: "info"; info: CampaignInfo }
  | { type: "lost"; message: string };

/** Failed runs listed one by one; the groups count them all. */
export const MAX_FAILED = 200;

export const idleCampaign = (): CampaignState => ({
  id: null, status: "idle", name: "", program: "", total: 0, done: 0, succeeded: 0, failed: 0, etaS: null, elapsedS: 0, seq: 0, failures: [], groups: [], headline: null, error: null, report: null, streamEnded: false,
});

export const campaignGoing = (s: CampaignStatus) => s === "starting" || s === "running";

function addToGroups(groups: FailureGroup[], where: string, code: string, index: number): FailureGroup[] {
  const next = [...groups];
  const i = next.findIndex((g) => g.where === where && g.code === code);
  if (i < 0) next.push({ where, code, count: 1, runs: [index] });
  else next[i] = { ...next[i], count: next[i].count + 1, runs: [...next[i].runs, index] };
  return next.sort((a, b) => b.count - a.count || a.where.localeCompare(b.where) || a.code.localeCompare(b.code));
}

/** The report's failure groups (docs/campaigns.md, "The report"). */
function reportGroups(report: Record<string, Json> | null): FailureGroup[] | null {
  const f = report?.failures;
  if (!Array.isArray(f)) return null;
  return f.map((g) => {
    const o = (g ?? {}) as Record<string, Json>;
    return { where: String(o.node ?? ""), code: String(o.code ?? ""), count: Number(o.count ?? 0), runs: Array.isArray(o.runs) ? o.runs.map(Number) : [] };
  });
}

function withInfo(s: CampaignState, info: CampaignInfo): CampaignState {
  const p = info.progress;
  const report = info.report ?? s.report;
  return {
    ...s,
    id: info.campaign_id,
    status: info.status,
    name: info.name,
    program: info.program,
    total: p.total,
    done: Math.max(s.done, p.done),
    succeeded: Math.max(s.succeeded, p.succeeded),
    failed: Math.max(s.failed, p.failed),
    etaS: p.eta_s,
    elapsedS: p.elapsed_s,
    error: info.error ?? s.error,
    report,
    headline: typeof report?.headline === "string" ? report.headline : s.headline,
    groups: reportGroups(report) ?? s.groups,
  };
}

/** The campaign state after one message of its event stream (one seen before is skipped). */
export function reduceCampaignEvent(s: CampaignState, ev: CampaignMessage | HelloMessage): CampaignState {
  if (ev.type === "hello") return s;
  if (ev.type === "stream_end") return { ...s, streamEnded: true, status: ev.status as CampaignStatus };
  if (ev.seq <= s.seq) return s;
  const n: CampaignState = { ...s, seq: ev.seq };
  switch (ev.type) {
    case "campaign_started":
      n.status = "running";
      n.name = ev.name;
      n.total = ev.runs;
      break;
    case "run_finished": {
      if (ev.ok) break;
      const e = (ev.error ?? {}) as Record<string, Json>;
      const routine = typeof e.routine === "string" ? e.routine : null;
      const node = typeof e.node === "string" ? e.node : null;
      // As the report groups them: a run that finished with parts left has no error.
      const code = ev.error ? String(e.code ?? "failed") : "E_PARTS_LEFT";
      const where = [routine, node].filter(Boolean).join("/") || (ev.error ? "(run)" : "(end)");
      const message = ev.error ? String(e.message ?? "") : `finished with ${ev.remaining ?? "?"} of ${ev.parts ?? "?"} parts not placed`;
      if (s.failures.length < MAX_FAILED) {
        n.failures = [...s.failures, { index: ev.index, seed: ev.seed, status: ev.status, code, routine, node, message, sceneName: ev.scene_name, replay: ev.replay }].sort((a, b) => a.index - b.index);
      }
      if (!s.report) n.groups = addToGroups(s.groups, where, code, ev.index);
      break;
    }
    case "campaign_progress":
      n.total = ev.total;
      n.done = ev.done;
      n.succeeded = ev.succeeded;
      n.failed = ev.failed;
      n.etaS = ev.eta_s;
      n.elapsedS = ev.elapsed_s;
      break;
    case "campaign_ended":
      n.status = ev.status as CampaignStatus;
      n.headline = ev.headline ?? s.headline;
      n.error = ev.error ?? s.error;
      n.etaS = null;
      break;
    default:
      assertNever(ev);
  }
  return n;
}

export function campaignReducer(s: CampaignState, a: CampaignAction): CampaignState {
  switch (a.type) {
    case "starting":
      return { ...idleCampaign(), status: "starting" };
    case "started":
      return withInfo({ ...idleCampaign(), status: "running" }, a.info);
    case "start_failed":
      return { ...idleCampaign(), status: "idle", error: a.message };
    case "events":
      return a.events.reduce(reduceCampaignEvent, s);
    case "info":
      return a.info.campaign_id === s.id ? withInfo(s, a.info) : s;
    case "lost":
      return { ...s, status: campaignGoing(s.status) ? "failed" : s.status, error: a.message };
    default:
      return assertNever(a);
  }
}
