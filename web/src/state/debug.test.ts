import { describe, expect, it } from "vitest";
import type { RunResult } from "../generated/api";
import { emptyProgram } from "../types";
import { liveBreakpoints, noCoverage, proved, withRun } from "./debug";
import { idleRun, runReducer, type RunAction, type RunMessage, type RunState } from "./run";

const result = (taken: [string, string, number][], untaken: [string, string][]): RunResult => ({
  status: "finished", error: null, steps: 1, wall_s: 1, plans: [], robot: { motion_s: 0, trajectories: 0 }, objects: { picked: 0, placed: 0 }, variables: {}, safe_state: [], faults: [],
  exception_paths: {
    taken: taken.map(([node, port, times]) => ({ routine: "main", node, port, times })),
    untaken: untaken.map(([node, port]) => ({ routine: "main", node, port, times: null })),
  },
});

describe("exception path coverage", () => {
  it("is the union of what the runs took, over the ports the latest run names", () => {
    let c = withRun(noCoverage(), "r1", result([], [["pick", "PlanFailure"], ["cap", "error"]]));
    expect(proved(c).proved).toEqual([]);
    expect(proved(c).unproved.map((p) => p.node)).toEqual(["cap", "pick"]);
    c = withRun(c, "r2", result([["pick", "PlanFailure", 1]], [["cap", "error"]]));
    // The same run told twice (stream end, then its result) counts once.
    c = withRun(c, "r2", result([["pick", "PlanFailure", 1]], [["cap", "error"]]));
    c = withRun(c, "r3", result([], [["pick", "PlanFailure"], ["cap", "error"]]));
    expect(c.runs).toEqual(["r1", "r2", "r3"]);
    expect(proved(c).proved.map((p) => p.node)).toEqual(["pick"]);
    expect(c.taken["main/pick/PlanFailure"]).toBe(1);
    // A port the program no longer has is no longer counted.
    c = withRun(c, "r4", result([], [["cap", "error"]]));
    expect(proved(c)).toEqual({ proved: [], unproved: [{ routine: "main", node: "cap", port: "error", times: null }] });
  });
});

describe("breakpoints", () => {
  it("are sent only for nodes the program has", () => {
    const doc = emptyProgram("p", "ur5_bin");
    expect(liveBreakpoints(doc, new Set(["main/end", "main/gone", "other/entry"]))).toEqual(["main/end"]);
  });
});

describe("the run paused", () => {
  let seq = 0;
  const ev = (e: Record<string, unknown>) => ({ run_id: "r1", t: seq * 0.1, seq: ++seq, ...e }) as unknown as RunMessage;
  const apply = (s: RunState, ...events: Record<string, unknown>[]) => runReducer(s, { type: "events", events: events.map(ev) } as RunAction);

  it("knows the node it is paused before and why, until it goes on", () => {
    let s = runReducer(idleRun(), { type: "started", id: "r1" });
    s = apply(s, { type: "node_entered", routine: "main", node: "entry" }, { type: "run_paused", routine: "main", node: "inc", reason: "breakpoint" });
    expect(s.status).toBe("paused");
    expect(s.paused).toEqual({ routine: "main", node: "inc", reason: "breakpoint" });
    // A step runs the node: no longer paused before it, though the run stays paused.
    s = apply(s, { type: "node_entered", routine: "main", node: "inc" });
    expect(s.paused).toBeNull();
    s = apply(s, { type: "node_left", routine: "main", node: "inc" }, { type: "run_paused", routine: "main", node: "wait", reason: "step" });
    expect(s.paused?.node).toBe("wait");
    s = apply(s, { type: "run_resumed" });
    expect(s.status).toBe("running");
    expect(s.paused).toBeNull();
  });
});
