import { describe, expect, it } from "vitest";
import type { RunRecord } from "../generated/api";
import { compareRuns, eventsUpTo, frameAt, labelsOf, loadRecord, prepareReplay, stateAt, stepsOf } from "./replay";

let seq = 0;
const ev = (t: number, e: Record<string, unknown>) => ({ run_id: "r1", seq: ++seq, t, ...e });
const entered = (t: number, node: string, routine = "main") => ev(t, { type: "node_entered", routine, node, step: seq });
const left = (t: number, node: string, port = "next", routine = "main") => ev(t, { type: "node_left", routine, node, port });
const variable = (t: number, name: string, value: unknown) => ev(t, { type: "variable_changed", name, value });

/** A run: entry, capture (perceives), pick (a plan, the robot moves), count, end. */
function record(over: Partial<RunRecord> = {}, pickPort = "ok"): RunRecord {
  seq = 0;
  const events = [
    entered(0, "entry"),
    left(0.01, "entry"),
    entered(0.02, "capture"),
    variable(0.5, "camera_perception", { objects: [{ id: "part_1" }] }),
    left(0.5, "capture", "ok"),
    entered(0.6, "pick"),
    ev(0.9, { type: "planning_finished", routine: "pick_place", node: "pick", invocation: 1, preplanned: false, ok: true, planning_s: 0.3, steps: [], trajectories: [], failure: null }),
    ev(1.0, { type: "robot_progress", routine: "pick_place", node: "move", elapsed: 0, fraction: 0, positions: [0, 0, 0, 0, 0, 0] }),
    ev(1.5, { type: "robot_progress", routine: "pick_place", node: "move", elapsed: 0.5, fraction: 1, positions: [1, 1, 1, 1, 1, 1] }),
    variable(1.5, "picked_objects", [{ id: "part_1" }]),
    left(1.6, "pick", pickPort),
    entered(1.7, "count"),
    variable(1.8, "n", 1),
    left(1.8, "count"),
    entered(2.0, "end"),
    left(2.0, "end", "done"),
    ev(2.1, { type: "run_ended", status: "finished", error: null }),
  ];
  return {
    format: "kilobot.run-record/1", run_id: "r1", status: "finished", program_name: "p", program: null, revision: 3, digest: "abc", cell: "ur5_bin", scene: null, seed: 0,
    options: { speed: 0, preplan: true, max_steps: null, breakpoints: [] }, faults: [], started_at: 0, ended_at: 3, duration_s: 2.1,
    events: events as unknown as RunRecord["events"], events_emitted: events.length, events_left_out: 0, variables: [],
    plans: [{ seq: 7, t: 0.9, routine: "pick_place", invocation: 1, node: "pick", preplanned: false, ok: true, planning_s: 0.3, steps: [], failure: null, trajectories: [{ node: "move", joint_names: ["a"], duration: 0.5, times: [0, 0.5], positions: [[0], [1]] }] }],
    perception: [], result: { status: "finished", error: null, steps: 5 } as unknown as RunRecord["result"],
    ...over,
  };
}

describe("replay of a record", () => {
  it("shows the run as it was at a moment: node, variables, trace", () => {
    const rp = prepareReplay(record());
    const early = stateAt(rp, 0.55);
    expect(early.active).toEqual({ routine: "main", node: "capture" });
    expect(early.variables).toEqual({ camera_perception: { objects: [{ id: "part_1" }] } });
    expect(early.trace).toEqual(["main/entry", "main/capture"]);
    expect(early.status).toBe("running");
    expect(early.t).toBe(0.55);
    const later = stateAt(rp, 1.75);
    expect(later.active).toEqual({ routine: "main", node: "count" });
    expect(later.variables.picked_objects).toEqual([{ id: "part_1" }]);
    expect(later.variables.n).toBeUndefined();
    expect(later.visited.has("main/pick")).toBe(true);
    // At the end: the run as it ended, with its result.
    const end = stateAt(rp, rp.duration);
    expect(end.status).toBe("finished");
    expect(end.variables.n).toBe(1);
    expect(end.result?.steps).toBe(5);
    // Back again: the same as before (a seek is not a fold from where the slider was).
    expect(stateAt(rp, 0.55)).toEqual(early);
  });

  it("seeks across checkpoints the same as folding every event", () => {
    seq = 0;
    const events = [entered(0, "entry")];
    for (let i = 1; i <= 950; i++) events.push(variable(i * 0.01, "i", i));
    const rp = prepareReplay(record({ events: events as unknown as RunRecord["events"], duration_s: 9.5 }));
    expect(rp.checkpoints.length).toBeGreaterThan(3);
    const at: [number, number | undefined][] = [[0, undefined], [2.005, 200], [4.0, 400], [6.013, 601], [9.5, 950]];
    for (const [t, i] of at) {
      expect(stateAt(rp, t).variables.i).toBe(i);
      expect(eventsUpTo(rp, t)).toBe((i ?? 0) + 1);
    }
  });

  it("gives the 3D view the robot's joints, the objects and the plan of that moment", () => {
    const rp = prepareReplay(record());
    expect(frameAt(rp, 0.7)).toMatchObject({ run_id: "r1", cell: "ur5_bin", positions: null, variables: { camera_perception: { objects: [{ id: "part_1" }] } }, trajectories: [] });
    const f = frameAt(rp, 1.55);
    expect(f.positions).toEqual([1, 1, 1, 1, 1, 1]);
    expect(f.variables.picked_objects).toEqual([{ id: "part_1" }]);
    expect(f.variables.n).toBeUndefined();
    expect(f.trajectories.map((t) => t.node)).toEqual(["move"]);
    expect(frameAt(rp, 1.2).positions).toEqual([0, 0, 0, 0, 0, 0]);
  });

  it("refuses a file that is not a record, saying what is wrong", () => {
    expect(() => loadRecord({ format: "kilobot.program/1" }, "x.json")).toThrow(/x\.json is not a KiloBot run record: format is "kilobot\.program\/1"/);
    expect(() => loadRecord([], "x.json")).toThrow(/not a JSON object/);
    expect(() => loadRecord({ ...record(), events: [{ type: "log" }] }, "y.json")).toThrow(/y\.json .*events\[0\] has no type or no time/);
    expect(loadRecord(JSON.parse(JSON.stringify(record())), "z.json").run_id).toBe("r1");
  });
});

describe("comparing two runs", () => {
  it("times each step, an invoking node spanning its routine", () => {
    const steps = stepsOf(record());
    expect(steps.map((s) => `${s.node}:${s.port}`)).toEqual(["entry:next", "capture:ok", "pick:ok", "count:next", "end:done"]);
    expect(steps[2].end! - steps[2].start).toBeCloseTo(1.0);
  });

  it("finds the first step left by another port", () => {
    const cmp = compareRuns(record(), record({}, "PlanFailure"), (_r, n) => `«${n}»`);
    expect(cmp.divergence).toEqual({ index: 2, kind: "outcome", message: "step 3: «pick» — run A left by ok, run B left by PlanFailure" });
  });

  it("finds the first step at another node, or where one run ended", () => {
    const a = record();
    const b = record();
    (b.events[11] as Record<string, unknown>).node = "recover";
    (b.events[13] as Record<string, unknown>).node = "recover";
    expect(compareRuns(a, b).divergence).toMatchObject({ index: 3, kind: "node", message: "step 4: run A ran main/count, run B ran main/recover" });
    const short = record({ events: record().events.slice(0, 11) });
    expect(compareRuns(a, short).divergence).toMatchObject({ index: 3, kind: "length", message: "step 4: run B had ended, run A went on to main/count" });
    expect(compareRuns(a, record()).divergence).toBeNull();
  });
});

describe("node labels of a record's program", () => {
  it("names a node by its label and routine, else by routine/id", () => {
    const program = { routines: [{ name: "main", nodes: [{ id: "cap", label: "Take image" }, { id: "count" }] }] };
    const label = labelsOf(program, (r, n) => `fallback ${r}/${n}`);
    expect(label("main", "cap")).toBe("Take image (main)");
    expect(label("main", "count")).toBe("fallback main/count");
    expect(labelsOf(null)("main", "x")).toBe("main/x");
  });
});
