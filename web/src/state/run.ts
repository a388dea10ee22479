// The run the editor shows: a reducer over the run's event stream and what the server says of it.
import { assertNever, type NodePlace, type RunError, type RunEvent, type RunInfo, type RunPaused, type RunResult, type RunSummary, type ServerMessage } from "../generated/api";
import type { PlanRow } from "../Timeline";

export type RunStatus = "idle" | "starting" | "running" | "paused" | "finished" | "failed" | "stopped" | "aborted";
export interface LogLine { t: number; level: string; text: string; routine?: string | null; node?: string | null }
/** A run's failure: the run result's `error`, and (from `run_ended`) the node inside a plan-routine it failed at. */
export type RunFailure = Partial<Pick<RunError, "code" | "routine" | "node" | "message">> & { inside?: NodePlace | null };

export interface RunState {
  id: string | null;
  status: RunStatus;
  /** Name of the program run, as the server states it (known once it has said). */
  program: string | null;
  /** The event stream: open, or lost and being opened again (null: no stream). */
  link: "open" | "reconnecting" | null;
  /** Highest event `seq` applied: a stream opened again resumes after it. */
  seq: number;
  active: { routine: string; node: string } | null;
  /** The node the run is paused before, and why; null while it goes (or runs a step). */
  paused: { routine: string; node: string; reason: RunPaused["reason"] } | null;
  preplan: { routine: string; node: string; state: string; reason: string } | null;
  robot: { node: string; fraction: number } | null;
  visited: Set<string>;
  trace: string[];
  variables: Record<string, unknown>;
  log: LogLine[];
  plans: PlanRow[];
  t: number;
  error: RunFailure | null;
  result: RunResult | null;
}

export type RunMessage = RunEvent | ServerMessage;

export type RunAction =
  | { type: "starting" }
  | { type: "started"; id: string }
  | { type: "start_failed"; message: string }
  /** A run found going on the server (after a reload): shown from its first event on. */
  | { type: "attach"; info: RunSummary }
  | { type: "events"; events: RunMessage[] }
  | { type: "link"; link: RunState["link"] }
  /** What the server says of the run (GET /api/runs/{id}), e.g. once its stream has closed. */
  | { type: "info"; info: RunInfo }
  | { type: "control"; status: string }
  /** The server no longer knows the run. */
  | { type: "lost"; message: string };

const ENDED: RunStatus[] = ["finished", "failed", "stopped", "aborted"];
export const isGoing = (s: RunStatus) => s === "starting" || s === "running" || s === "paused";
export const hasEnded = (s: RunStatus) => ENDED.includes(s);

export const idleRun = (): RunState => ({
  id: null, status: "idle", program: null, link: null, seq: 0, active: null, paused: null, preplan: null, robot: null, visited: new Set(), trace: [], variables: {}, log: [], plans: [], t: 0, error: null, result: null,
});

function statusOf(s: string, fallback: RunStatus): RunStatus {
  return (["starting", "running", "paused", ...ENDED] as string[]).includes(s) ? (s as RunStatus) : fallback;
}

function planRow(rows: PlanRow[], routine: string, invocation: number): [PlanRow[], PlanRow] {
  const key = `${routine}#${invocation}`;
  const next = [...rows];
  let i = next.findIndex((r) => r.key === key);
  if (i < 0) {
    next.push({ key, routine, invocation });
    i = next.length - 1;
  }
  const row = { ...next[i] };
  next[i] = row;
  return [next, row];
}

/** Hit/miss and waiting of each invocation from the run result (docs/language.md §8 `plans`). */
export function mergePlans(rows: PlanRow[], result: RunResult | null | undefined): PlanRow[] {
  let out = rows;
  for (const p of result?.plans ?? []) {
    const [next, r] = planRow(out, p.routine, p.invocation);
    if (p.hit !== undefined) r.hit = p.hit;
    if (p.preplanned !== undefined) r.preplanned = p.preplanned;
    if (p.result && !r.result) r.result = p.result;
    out = next;
  }
  return out;
}

/**
 * How a failed run marks node `node` of `routine`: `failed` where it failed — for a plan-routine
 * that could not be planned, the node inside it the planner could not satisfy — and
 * `failed_inside` on the node that invoked it; null elsewhere (or when the run did not fail).
 */
export function failureMark(run: Pick<RunState, "status" | "error">, routine: string, node: string): "failed" | "failed_inside" | null {
  const e = run.error;
  if (run.status !== "failed" || !e?.node) return null;
  const at = e.routine === routine && e.node === node;
  if (e.inside) {
    if (e.inside.routine === routine && e.inside.node === node) return "failed";
    return at ? "failed_inside" : null;
  }
  return at ? "failed" : null;
}

/** The routine and node a failure is best shown at (inside the plan-routine when it is known there). */
export const failureFocus = (e: RunFailure | null | undefined) => (e?.inside ? e.inside : e?.node ? { routine: e.routine ?? null, node: e.node } : null);

const failedAt = (e: RunFailure | null) => (e?.node ? { routine: String(e.routine), node: String(e.node) } : null);

/** The run state after one message of the run's event stream (an event seen before is skipped). */
export function reduceEvent(s: RunState, ev: RunMessage): RunState {
  const seq = "seq" in ev && typeof ev.seq === "number" ? ev.seq : null;
  if (seq !== null && seq <= s.seq) return s;
  const n: RunState = { ...s, t: "t" in ev && typeof ev.t === "number" ? ev.t : s.t, seq: seq ?? s.seq };
  switch (ev.type) {
    case "node_entered":
      n.active = { routine: ev.routine, node: ev.node };
      n.paused = null;
      n.trace = [...s.trace, `${ev.routine}/${ev.node}`];
      break;
    case "node_left":
      n.visited = new Set(s.visited);
      n.visited.add(`${ev.routine}/${ev.node}`);
      break;
    case "variable_changed":
      n.variables = { ...s.variables, [ev.name]: ev.value };
      break;
    case "log":
      n.log = [...s.log, { t: ev.t, level: ev.level, text: ev.message, routine: ev.routine, node: ev.node }].slice(-500);
      break;
    case "preplan_position":
      n.preplan = ev.node && ev.routine ? { routine: ev.routine, node: ev.node, state: ev.state, reason: ev.reason } : null;
      break;
    case "planning_started": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.planStart = ev.t;
      r.preplanned = ev.preplanned;
      n.plans = rows;
      break;
    }
    case "planning_finished": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.planEnd = ev.t;
      if (r.planStart === undefined) r.planStart = ev.t - ev.planning_s;
      r.preplanned = ev.preplanned;
      r.result = ev.ok ? "ok" : "failed";
      r.failure = ev.failure ? String((ev.failure as Record<string, unknown>).message ?? "") : undefined;
      n.plans = rows;
      if (!ev.ok && ev.failure) {
        const f = ev.failure as Record<string, unknown>;
        n.log = [...s.log, { t: ev.t, level: "warning", text: `no plan for ${ev.routine} #${ev.invocation}: ${String(f.message ?? "")}`, routine: (f.routine as string) ?? ev.routine, node: (f.node as string) ?? ev.node }].slice(-500);
      }
      break;
    }
    case "waiting_started": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.waitStart = ev.t;
      n.plans = rows;
      break;
    }
    case "waiting_finished": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.waitEnd = ev.t;
      if (r.waitStart === undefined) r.waitStart = ev.t - ev.waiting_s;
      r.hit = ev.hit;
      n.plans = rows;
      break;
    }
    case "run_paused":
      n.status = "paused";
      if (ev.node && ev.routine) {
        n.active = { routine: ev.routine, node: ev.node };
        n.paused = { routine: ev.routine, node: ev.node, reason: ev.reason };
      }
      break;
    case "run_resumed":
      n.status = "running";
      n.paused = null;
      break;
    case "robot_progress":
      n.robot = { node: ev.node, fraction: ev.fraction };
      break;
    case "run_ended":
      n.status = statusOf(ev.status, "failed");
      n.error = ev.error ? { ...(ev.error as RunFailure), inside: ev.inside ?? null } : s.error;
      n.active = n.status === "failed" ? failedAt(n.error) : null;
      n.paused = null;
      n.preplan = null;
      n.robot = null;
      break;
    case "stream_end":
      if (isGoing(s.status)) n.status = statusOf(ev.status, "failed");
      n.link = null;
      break;
    case "hello":
      n.link = "open";
      break;
    case "param_edited":
    case "scene_status":
      break;
    default:
      assertNever(ev);
  }
  return n;
}

export function runReducer(s: RunState, a: RunAction): RunState {
  switch (a.type) {
    case "starting":
      return { ...idleRun(), status: "starting" };
    case "started":
      return { ...s, id: a.id, status: "running" };
    case "start_failed":
      return { ...s, status: "failed", error: { message: a.message } };
    case "attach":
      return { ...idleRun(), id: a.info.run_id, program: a.info.program, status: statusOf(a.info.status, "running") };
    case "events":
      return a.events.reduce(reduceEvent, s);
    case "link":
      return s.link === a.link ? s : { ...s, link: a.link };
    case "info": {
      if (a.info.run_id !== s.id) return s;
      const result = a.info.result ?? null;
      // The result says why a run failed even when the stream lost its run_ended event.
      const error = s.error ?? (result?.error as RunFailure | null | undefined) ?? null;
      const status = result ? statusOf(result.status, s.status) : statusOf(a.info.status, s.status);
      const ended = hasEnded(status);
      return {
        ...s,
        status,
        program: a.info.program,
        result,
        error,
        link: ended ? null : s.link,
        active: ended ? (status === "failed" ? failedAt(error) : null) : s.active,
        paused: ended ? null : s.paused,
        preplan: ended ? null : s.preplan,
        robot: ended ? null : s.robot,
        plans: mergePlans(s.plans, result),
      };
    }
    case "control":
      return hasEnded(s.status) ? s : { ...s, status: statusOf(a.status, s.status) };
    case "lost":
      return { ...s, status: hasEnded(s.status) ? s.status : "failed", link: null, error: s.error ?? { message: a.message } };
  }
}
