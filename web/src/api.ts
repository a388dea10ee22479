// Thin client of the server's HTTP API; the message types are generated from the server.
import type {
  CellInfo,
  CompileResponse,
  JointsResponse,
  ProgramList,
  RunInfo,
  RunRequest,
  SceneInfo,
  SelectRequest,
  StoredProgram,
} from "./generated/api";
import type { Catalog, ProgramDoc } from "./types";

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
  catalog: () => call<Catalog>("GET", "api/catalog"),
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
  select: (req: SelectRequest) => call<Record<string, unknown>>("POST", "api/scene/select", req),
  joints: (cell: string, frame?: string) =>
    call<JointsResponse>("GET", `api/scene/joints?cell=${encodeURIComponent(cell)}${frame ? `&frame=${encodeURIComponent(frame)}` : ""}`),
};

export function wsUrl(path: string): string {
  const u = new URL(path, window.location.href);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  return u.toString();
}
