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
  type JointsResponse,
  type ProgramList,
  type RunInfo,
  type RunList,
  type RunRequest,
  type SceneInfo,
  type SelectRequest,
  type StoredProgram,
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
  runs: () => call<RunList>("GET", "api/runs"),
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
};

export function wsUrl(path: string): string {
  const u = new URL(path, window.location.href);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  return u.toString();
}
