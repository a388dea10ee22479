import { describe, expect, it } from "vitest";
import type { RunInfo } from "../generated/api";
import { failureFocus, failureMark, idleRun, runReducer, type RunAction, type RunMessage, type RunState } from "./run";

const apply = (s: RunState, ...actions: RunAction[]) => actions.reduce(runReducer, s);
let seq = 0;
const ev = (e: Record<string, unknown>) => ({ run_id: "r1", t: seq * 0.1, seq: ++seq, ...e }) as unknown as RunMessage;
const entered = (node: string) => ev({ type: "node_entered", routine: "main", node });

const info = (over: Partial<RunInfo>): RunInfo => ({
  run_id: "r1", status: "failed", program: "p", cell: "ur5_bin", scene: null, speed: 1, started_at: 0, ended_at: 1, events: 3, counts: null, error_code: null, result: null, ...over,
});

describe("runReducer", () => {
  it("follows the events of a run", () => {
    seq = 0;
    const s = apply(idleRun(), { type: "starting" }, { type: "started", id: "r1" }, { type: "events", events: [entered("entry"), ev({ type: "node_left", routine: "main", node: "entry" }), entered("wait")] });
    expect(s.status).toBe("running");
    expect(s.trace).toEqual(["main/entry", "main/wait"]);
    expect(s.active).toEqual({ routine: "main", node: "wait" });
    expect(s.visited.has("main/entry")).toBe(true);
    expect(s.seq).toBe(3);
  });

  it("skips events it has seen (a stream opened again replays from its last seq)", () => {
    seq = 0;
    const a = entered("entry");
    const b = entered("wait");
    const s = apply(idleRun(), { type: "started", id: "r1" }, { type: "events", events: [a, b] }, { type: "events", events: [b, entered("end")] });
    expect(s.trace).toEqual(["main/entry", "main/wait", "main/end"]);
  });

  it("shows the server's error when the stream lost the run_ended event", () => {
    seq = 0;
    const err = { code: "E_ROBOT", routine: "main", node: "move", message: "the robot faulted", inside: null };
    let s = apply(idleRun(), { type: "started", id: "r1" }, { type: "events", events: [entered("move"), { type: "stream_end", run_id: "r1", status: "failed" }] });
    expect(s.status).toBe("failed");
    expect(s.error).toBeNull();
    s = apply(s, { type: "info", info: info({ result: { status: "failed", error: err, steps: 1, wall_s: 1, plans: [], robot: { motion_s: 0, trajectories: 0 }, objects: { picked: 0, placed: 0 }, variables: {}, safe_state: [], faults: [], exception_paths: { taken: [], untaken: [] } } }) });
    expect(s.error?.message).toBe("the robot faulted");
    expect(s.error?.code).toBe("E_ROBOT");
    expect(s.active).toEqual({ routine: "main", node: "move" });
  });

  it("keeps the error of run_ended over the result's", () => {
    seq = 0;
    const s = apply(
      idleRun(),
      { type: "started", id: "r1" },
      { type: "events", events: [ev({ type: "run_ended", status: "failed", error: { code: "E_EXPR", routine: "main", node: "check", message: "bad" } })] },
      { type: "info", info: info({}) },
    );
    expect(s.error?.code).toBe("E_EXPR");
  });

  it("marks a dropped stream and attaches to a run found going", () => {
    const s = apply(idleRun(), { type: "attach", info: info({ run_id: "r9", status: "running" }) }, { type: "link", link: "reconnecting" });
    expect(s.id).toBe("r9");
    expect(s.status).toBe("running");
    expect(s.link).toBe("reconnecting");
    const open = apply(s, { type: "events", events: [{ type: "hello", protocol: 1, stream: "run" }] });
    expect(open.link).toBe("open");
  });

  it("ignores what the server says of another run", () => {
    const s = apply(idleRun(), { type: "started", id: "r2" });
    expect(apply(s, { type: "info", info: info({}) })).toBe(s);
  });

  it("does not let a late control answer undo the end", () => {
    seq = 0;
    const s = apply(idleRun(), { type: "started", id: "r1" }, { type: "events", events: [ev({ type: "run_ended", status: "stopped", error: null })] }, { type: "control", status: "running" });
    expect(s.status).toBe("stopped");
  });

  it("marks a failure inside a plan-routine there, and its invoking node as failed inside", () => {
    const error = { code: "E_UNHANDLED_EXCEPTION", routine: "main", node: "inv", message: "no plan", inside: { routine: "pick", node: "grasp" } };
    const run = { status: "failed" as const, error };
    expect(failureMark(run, "pick", "grasp")).toBe("failed");
    expect(failureMark(run, "main", "inv")).toBe("failed_inside");
    expect(failureMark(run, "main", "other")).toBeNull();
    expect(failureFocus(error)).toEqual({ routine: "pick", node: "grasp" });
    // a failure at a node itself marks that node only
    const plain = { status: "failed" as const, error: { ...error, inside: null } };
    expect(failureMark(plain, "main", "inv")).toBe("failed");
    expect(failureMark(plain, "pick", "grasp")).toBeNull();
    expect(failureFocus(plain.error)).toEqual({ routine: "main", node: "inv" });
    expect(failureMark({ status: "running", error: null }, "main", "inv")).toBeNull();
  });
});
