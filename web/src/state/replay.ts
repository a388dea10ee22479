// Replaying a run's record (GET /api/runs/{id}/record, or a record file): the run as it was
// at any moment, what the 3D view shows then, and two runs compared step by step.
//
// The run at a moment is the run reducer (state/run.ts) over the record's events up to then,
// so a replay shows exactly what the live view showed; checkpoints every CHECKPOINT_EVERY
// events keep a seek short.
import type { ReplayFrame, RecordTrajectory, RunRecord } from "../generated/api";
import { idleRun, mergePlans, reduceEvent, type RunMessage, type RunState, type RunStatus } from "./run";

export const RECORD_FORMAT = "kilobot.run-record/1";
/** Events between two kept states of a replay. */
const CHECKPOINT_EVERY = 200;

export interface Replay {
  record: RunRecord;
  /** The record's events, oldest first. */
  events: RunMessage[];
  /** `t` of each event (seconds since the run started), never decreasing. */
  times: number[];
  /** The run after the first `index` events. */
  checkpoints: { index: number; state: RunState }[];
  /** Robot joints known after each motion report: [event index, joint positions]. */
  joints: { index: number; positions: number[] }[];
  /** Time of the last event, seconds. */
  duration: number;
}

/** A record read from a file or the server; an Error saying what is wrong (named `where`) when it is not one. */
export function loadRecord(raw: unknown, where: string): RunRecord {
  const bad = (what: string) => new Error(`${where} is not a KiloBot run record: ${what}`);
  if (!raw || typeof raw !== "object" || Array.isArray(raw)) throw bad("not a JSON object");
  const r = raw as Record<string, unknown>;
  if (r.format !== RECORD_FORMAT) throw bad(`format is ${JSON.stringify(r.format ?? null)}, expected ${JSON.stringify(RECORD_FORMAT)}`);
  if (typeof r.run_id !== "string" || !r.run_id) throw bad("no run_id");
  if (!Array.isArray(r.events)) throw bad("events is not a list");
  r.events.forEach((e, i) => {
    if (!e || typeof e !== "object" || typeof (e as { type?: unknown }).type !== "string" || typeof (e as { t?: unknown }).t !== "number") {
      throw bad(`events[${i}] has no type or no time t`);
    }
  });
  for (const k of ["plans", "perception", "variables"] as const) if (r[k] !== undefined && !Array.isArray(r[k])) throw bad(`${k} is not a list`);
  const rec = r as unknown as RunRecord;
  return { ...rec, plans: rec.plans ?? [], perception: rec.perception ?? [], variables: rec.variables ?? [] };
}

const ENDED: RunStatus[] = ["finished", "failed", "stopped", "aborted"];

function start(record: RunRecord): RunState {
  return { ...idleRun(), id: record.run_id, program: record.program_name, status: "running" };
}

/** What a replay needs of a record, worked out once. */
export function prepareReplay(record: RunRecord): Replay {
  const events = [...(record.events as unknown as RunMessage[])].sort((a, b) => seqOf(a) - seqOf(b));
  const times: number[] = [];
  let last = 0;
  for (const e of events) {
    last = Math.max(last, timeOf(e));
    times.push(last);
  }
  const checkpoints = [{ index: 0, state: start(record) }];
  const joints: Replay["joints"] = [];
  let s = checkpoints[0].state;
  events.forEach((e, i) => {
    s = reduceEvent(s, e);
    if (e.type === "robot_progress" && e.positions?.length) joints.push({ index: i + 1, positions: e.positions });
    else if (e.type === "variable_changed" && e.name === "jps" && isNumbers(e.value)) joints.push({ index: i + 1, positions: e.value });
    if ((i + 1) % CHECKPOINT_EVERY === 0) checkpoints.push({ index: i + 1, state: s });
  });
  return { record, events, times, checkpoints, joints, duration: Math.max(last, record.duration_s ?? 0) };
}

const seqOf = (e: RunMessage) => ("seq" in e && typeof e.seq === "number" ? e.seq : 0);
const timeOf = (e: RunMessage) => ("t" in e && typeof e.t === "number" ? e.t : 0);
const isNumbers = (v: unknown): v is number[] => Array.isArray(v) && v.length > 0 && v.every((x) => typeof x === "number");

/** How many of the replay's events happened at or before `t`. */
export function eventsUpTo(rp: Replay, t: number): number {
  let lo = 0;
  let hi = rp.times.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (rp.times[mid] <= t) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

/** The run as it was at `t` (seconds since it started): canvas highlight, trace, variables, log, timeline. */
export function stateAt(rp: Replay, t: number): RunState {
  const n = eventsUpTo(rp, t);
  let k = rp.checkpoints.length - 1;
  while (rp.checkpoints[k].index > n) k--;
  let s = rp.checkpoints[k].state;
  for (let i = rp.checkpoints[k].index; i < n; i++) s = reduceEvent(s, rp.events[i]);
  if (n === rp.events.length) {
    // At the end: the run as it ended, with its result (a record cut short still ends so).
    const status = rp.record.status as RunStatus;
    if (ENDED.includes(status)) s = { ...s, status };
    const result = (rp.record.result ?? null) as RunState["result"];
    if (result) s = { ...s, result, plans: mergePlans(s.plans, result) };
  }
  return { ...s, t: Math.min(Math.max(t, 0), rp.duration) };
}

/** Whether `name` is a variable the 3D view draws (perceived, held and placed objects). */
export const drawnVariable = (name: string) => name.endsWith("_perception") || name === "picked_objects" || name === "placed_objects";

/** What the 3D view shows at `t`: the robot's joints, the objects, the tool paths of the plan made last. */
export function frameAt(rp: Replay, t: number, state: RunState = stateAt(rp, t)): ReplayFrame {
  const n = eventsUpTo(rp, t);
  let positions: number[] | null = null;
  for (let i = rp.joints.length - 1; i >= 0; i--) {
    if (rp.joints[i].index <= n) {
      positions = rp.joints[i].positions;
      break;
    }
  }
  const variables: Record<string, unknown> = {};
  for (const [k, v] of Object.entries(state.variables)) if (drawnVariable(k)) variables[k] = v;
  let trajectories: RecordTrajectory[] = [];
  for (const p of rp.record.plans) {
    if (p.t > t) break;
    if (p.trajectories.length) trajectories = p.trajectories;
  }
  return { run_id: rp.record.run_id, cell: rp.record.cell ?? "", t: Math.max(0, t), positions, variables: variables as ReplayFrame["variables"], trajectories };
}

// ------------------------------------------------------------------ comparing two runs

/** A node as people read it, from a program document: `label (routine)`, else `routine/id`. */
export function labelsOf(program: unknown, fallback?: (routine: string, node: string) => string): (routine: string, node: string) => string {
  const labels = new Map<string, string>();
  const routines = (program as { routines?: { name?: string; nodes?: { id?: string; label?: string | null }[] }[] } | null)?.routines;
  for (const r of Array.isArray(routines) ? routines : []) {
    for (const n of Array.isArray(r.nodes) ? r.nodes : []) if (n.label && n.id) labels.set(`${r.name}/${n.id}`, `${n.label} (${r.name})`);
  }
  return (routine, node) => labels.get(`${routine}/${node}`) ?? (fallback ? fallback(routine, node) : `${routine}/${node}`);
}

/** One node a run executed: when it was entered and left, and by which port. */
export interface Step {
  routine: string;
  node: string;
  start: number;
  /** When it was left (null: the run ended in it). */
  end: number | null;
  port: string | null;
}

/** Every node the run entered, in order (a routine's invoking node spans the routine it runs). */
export function stepsOf(record: RunRecord): Step[] {
  const steps: Step[] = [];
  const open: number[] = [];
  for (const e of prepareEvents(record)) {
    if (e.type === "node_entered") {
      open.push(steps.length);
      steps.push({ routine: e.routine, node: e.node, start: e.t, end: null, port: null });
    } else if (e.type === "node_left") {
      for (let k = open.length - 1; k >= 0; k--) {
        const st = steps[open[k]];
        if (st.routine === e.routine && st.node === e.node) {
          st.end = e.t;
          st.port = e.port;
          open.splice(k, 1);
          break;
        }
      }
    }
  }
  return steps;
}

const prepareEvents = (record: RunRecord) => [...(record.events as unknown as RunMessage[])].sort((a, b) => seqOf(a) - seqOf(b));

export const stepTime = (s: Step | undefined) => (s && s.end !== null ? s.end - s.start : null);
const stepKey = (s: Step) => `${s.routine}/${s.node}`;

export interface Divergence {
  /** Index in the steps of both runs (from 0). */
  index: number;
  kind: "node" | "outcome" | "length";
  message: string;
}

export interface Comparison {
  a: Step[];
  b: Step[];
  divergence: Divergence | null;
}

/** Two runs step by step, and the first step where they differ: another node, or the same node left by another port. */
export function compareRuns(a: RunRecord, b: RunRecord, label: (routine: string, node: string) => string = (r, n) => `${r}/${n}`): Comparison {
  const sa = stepsOf(a);
  const sb = stepsOf(b);
  const name = (s: Step) => label(s.routine, s.node);
  let divergence: Divergence | null = null;
  for (let i = 0; i < Math.max(sa.length, sb.length) && !divergence; i++) {
    const x = sa[i];
    const y = sb[i];
    if (!x || !y) {
      const [ended, other, go] = !x ? ["A", "B", y] : ["B", "A", x];
      divergence = { index: i, kind: "length", message: `step ${i + 1}: run ${ended} had ended, run ${other} went on to ${name(go!)}` };
    } else if (stepKey(x) !== stepKey(y)) {
      divergence = { index: i, kind: "node", message: `step ${i + 1}: run A ran ${name(x)}, run B ran ${name(y)}` };
    } else if (x.port !== y.port) {
      const how = (s: Step) => (s.port ? `left by ${s.port}` : "did not leave it");
      divergence = { index: i, kind: "outcome", message: `step ${i + 1}: ${name(x)} — run A ${how(x)}, run B ${how(y)}` };
    }
  }
  return { a: sa, b: sb, divergence };
}
