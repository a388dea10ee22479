// Thin client of the server's HTTP API; the message types are generated from the server.
import {
  PROTOCOL_VERSION,
  type Campaign,
  type CampaignFile,
  type CampaignInfo,
  type CampaignList,
  type CampaignRequest,
  type CampaignRun,
  type CellInfo,
  type CompileResponse,
  type History,
  type JointsResponse,
  type TeachResponse,
  type ReachRequest,
  type ReachResponse,
  type ProgramList,
  type ReplayFrame,
  type RunInfo,
  type RunList,
  type RunRecord,
  type RunRequest,
  type SceneInfo,
  type SelectRequest,
  type SnippetBody,
  type SnippetDocument,
  type SnippetInfo,
  type SnippetList,
  type StoredProgram,
  type TemplateList,
  type TemplateProgram,
} from "./generated/api";
import type { Catalog, ProgramDoc } from "./types";

/** Why this page refuses the server (it speaks another protocol); null while it does not. */
let refusal: string | null = null;

/**
 * Check the protocol version a server states (the catalog, each WebSocket's hello). When it
 * is not this page's, the page refuses the server from then on: every request that would
 * send something (save, compile, run…) fails without being sent. Returns the refusal, or null.
 */
export function checkProtocol(server: number): string | null {
  if (server !== PROTOCOL_VERSION) {
    refusal = `server speaks protocol ${server}, this page speaks ${PROTOCOL_VERSION}; reload`;
  }
  return refusal;
}

let catalogRequest: Promise<Catalog> | null = null;

/** The server's catalog, fetched once (again after a failure); it states the server's protocol. */
function serverCatalog(): Promise<Catalog> {
  if (!catalogRequest) {
    const req = call<Catalog>("GET", "api/catalog");
    req.catch(() => {
      if (catalogRequest === req) catalogRequest = null;
    });
    catalogRequest = req;
  }
  return catalogRequest;
}

export class ApiError extends Error {
  status: number;
  detail: unknown;
  constructor(status: number, detail: unknown) {
    super(typeof detail === "string" ? detail : detailText(detail));
    this.status = status;
    this.detail = detail;
  }
}

function detailText(d: unknown): string {
  if (d && typeof d === "object") {
    const o = d as Record<string, unknown>;
    if (typeof o.message === "string") return o.message;
    return JSON.stringify(d);
  }
  return String(d);
}

async function call<T>(method: string, path: string, body?: unknown): Promise<T> {
  if (method !== "GET") {
    // Nothing is sent before the server is known to speak this page's protocol.
    const refused = checkProtocol((await serverCatalog()).protocol);
    if (refused) throw new ApiError(0, refused);
  }
  const r = await fetch(path, {
    method,
    headers: body === undefined ? {} : { "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
    credentials: "same-origin",
  });
  if (r.status === 204) return undefined as T;
  const text = await r.text();
  let data: unknown = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = text;
  }
  if (!r.ok) {
    const detail = data && typeof data === "object" && "detail" in data ? (data as { detail: unknown }).detail : data;
    throw new ApiError(r.status, detail);
  }
  return data as T;
}

export const api = {
  catalog: serverCatalog,
  programs: () => call<ProgramList>("GET", "api/programs"),
  program: (name: string) => call<StoredProgram>("GET", `api/programs/${encodeURIComponent(name)}`),
  save: (name: string, program: ProgramDoc, revision: number) =>
    call<StoredProgram>("PUT", `api/programs/${encodeURIComponent(name)}`, { program, revision }),
  /** The kept earlier versions of a stored program, newest first. */
  history: (name: string) => call<History>("GET", `api/programs/${encodeURIComponent(name)}/history`),
  /** One version of a stored program (a kept one, or the current one). */
  version: (name: string, revision: number) => call<StoredProgram>("GET", `api/programs/${encodeURIComponent(name)}/history/${revision}`),
  /** Make kept version `revision` current again, as a new revision; `base` is the current one the editor knows (409 else). */
  restore: (name: string, revision: number, base: number) =>
    call<StoredProgram>("POST", `api/programs/${encodeURIComponent(name)}/restore`, { revision, base_revision: base }),
  /** The shipped applications New offers as templates. */
  templates: () => call<TemplateList>("GET", "api/templates"),
  /** A template's program document, as shipped. */
  template: (name: string) => call<TemplateProgram>("GET", `api/templates/${encodeURIComponent(name)}`),
  compile: (program: ProgramDoc) => call<CompileResponse>("POST", "api/compile", program),
  cells: () => call<CellInfo[]>("GET", "api/cells"),
  scenes: () => call<SceneInfo[]>("GET", "api/scenes"),
  startRun: (req: Partial<RunRequest>) => call<RunInfo>("POST", "api/runs", req),
  control: (id: string, action: "stop" | "pause" | "resume" | "step") =>
    call<RunInfo>("POST", `api/runs/${id}/${action}`),
  run: (id: string) => call<RunInfo>("GET", `api/runs/${id}`),
  /** Replace the breakpoints of a going run (`routine/node` or node ids). */
  setBreakpoints: (id: string, breakpoints: RunRequest["breakpoints"]) =>
    call<RunInfo>("PUT", `api/runs/${id}/breakpoints`, { breakpoints }),
  snippets: () => call<SnippetList>("GET", "api/snippets"),
  snippet: (name: string) => call<SnippetDocument>("GET", `api/snippets/${encodeURIComponent(name)}`),
  saveSnippet: (name: string, body: SnippetBody) => call<SnippetInfo>("PUT", `api/snippets/${encodeURIComponent(name)}`, body),
  deleteSnippet: (name: string) => call<null>("DELETE", `api/snippets/${encodeURIComponent(name)}`),
  runs: () => call<RunList>("GET", "api/runs"),
  /** The record of an ended run (everything it did, one file); `recordUrl` downloads it. */
  record: (id: string) => call<RunRecord>("GET", recordUrl(id)),
  /** Show a recorded run's moment in the 3D view (answers once it is drawn). */
  replayFrame: (frame: ReplayFrame) => call<Record<string, unknown>>("POST", "api/replay/frame", frame),
  select: (req: SelectRequest) => call<Record<string, unknown>>("POST", "api/scene/select", req),
  startCampaign: (req: Partial<CampaignRequest>) => call<CampaignInfo>("POST", "api/campaigns", req),
  campaign: (id: string) => call<CampaignInfo>("GET", `api/campaigns/${encodeURIComponent(id)}`),
  campaigns: () => call<CampaignList>("GET", "api/campaigns"),
  campaignFiles: () => call<CampaignFile[]>("GET", "api/campaigns/files"),
  campaignFile: (name: string) => call<Campaign>("GET", `api/campaigns/files/${encodeURIComponent(name)}`),
  stopCampaign: (id: string) => call<CampaignInfo>("POST", `api/campaigns/${encodeURIComponent(id)}/stop`),
  campaignRun: (id: string, index: number) => call<CampaignRun>("GET", `api/campaigns/${encodeURIComponent(id)}/runs/${index}`),
  joints: (cell: string, frame?: string) =>
    call<JointsResponse>("GET", `api/scene/joints?cell=${encodeURIComponent(cell)}${frame ? `&frame=${encodeURIComponent(frame)}` : ""}`),
  /** Whether the cell's robot reaches a target (IK). */
  reach: (req: ReachRequest) => call<ReachResponse>("POST", "api/scene/reach", req),
  /** Where the robot is now (the going run's robot, else home), and the poses taught from it. */
  teach: (q: { cell: string; frame?: string; objectType?: string; scene?: string }) =>
    call<TeachResponse>("GET", `api/scene/teach?${new URLSearchParams({ cell: q.cell, ...(q.frame ? { frame: q.frame } : {}), ...(q.objectType ? { object_type: q.objectType } : {}), ...(q.scene ? { scene: q.scene } : {}) }).toString()}`),
};

export const recordUrl = (id: string) => `api/runs/${encodeURIComponent(id)}/record`;

export function wsUrl(path: string): string {
  const u = new URL(path, window.location.href);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  return u.toString();
}
