import { describe, expect, it } from "vitest";
import { emptyProgram } from "../types";
import { initialProgram, isDirty, programReducer, withParams, withPositions, type ProgramAction, type ProgramState } from "./program";

const start = () => initialProgram(emptyProgram("p", "ur5_bin"));
const run = (s: ProgramState, ...actions: ProgramAction[]) => actions.reduce(programReducer, s);
const setSeconds = (v: number, group?: string): ProgramAction => ({
  type: "edit",
  update: (d) => withParams(d, "main", "end", { seconds: v }),
  group,
});
const seconds = (s: ProgramState) => s.doc.routines[0].nodes.find((n) => n.id === "end")?.params?.seconds;

describe("programReducer", () => {
  it("makes one undo step of the edits of one gesture", () => {
    const s = run(start(), setSeconds(1, "field"), setSeconds(12, "field"), setSeconds(123, "field"));
    expect(s.past).toHaveLength(1);
    expect(seconds(s)).toBe(123);
    const u = run(s, { type: "undo" });
    expect(seconds(u)).toBeUndefined();
    expect(u.past).toHaveLength(0);
  });

  it("starts a new step when the gesture ends or another one begins", () => {
    const s = run(start(), setSeconds(1, "a"), setSeconds(2, "a"), { type: "end_group" }, setSeconds(3, "a"), setSeconds(4, "b"), setSeconds(5));
    expect(s.past).toHaveLength(4);
    expect(seconds(run(s, { type: "undo" }))).toBe(4);
    expect(seconds(run(s, { type: "undo" }, { type: "undo" }))).toBe(3);
    expect(seconds(run(s, { type: "undo" }, { type: "undo" }, { type: "undo" }))).toBe(2);
  });

  it("makes one step of a drag of cards", () => {
    const drag = (x: number): ProgramAction => ({ type: "edit", update: (d) => withPositions(d, "main", [{ id: "end", x, y: 0 }]), group: "drag:main" });
    const s = run(start(), drag(10), drag(20.4), drag(30.6), { type: "end_group" }, drag(50), { type: "end_group" });
    expect(s.past).toHaveLength(2);
    expect(s.doc.routines[0].nodes[1].position).toEqual([50, 0]);
    expect(run(s, { type: "undo" }).doc.routines[0].nodes[1].position).toEqual([31, 0]);
  });

  it("redoes what was undone, and an edit clears the redo steps", () => {
    const s = run(start(), setSeconds(1), setSeconds(2), { type: "undo" });
    expect(seconds(s)).toBe(1);
    expect(s.future).toHaveLength(1);
    expect(seconds(run(s, { type: "redo" }))).toBe(2);
    const e = run(s, setSeconds(7));
    expect(e.future).toHaveLength(0);
    expect(run(e, { type: "redo" })).toBe(e);
  });

  it("does not record an edit that changes nothing", () => {
    const s = start();
    expect(run(s, { type: "edit", update: (d) => d })).toBe(s);
    expect(run(s, { type: "edit", update: (d) => withParams(d, "main", "missing", {}) })).toBe(s);
  });

  it("tells unsaved edits apart, undone ones included", () => {
    const s = start();
    expect(isDirty(s)).toBe(false);
    const e = run(s, setSeconds(1));
    expect(isDirty(e)).toBe(true);
    expect(isDirty(run(e, { type: "undo" }))).toBe(false);
    expect(isDirty(run(e, { type: "saved", doc: e.doc }))).toBe(false);
    expect(isDirty(run(s, { type: "load", doc: emptyProgram("q", "ur5_bin"), saved: false }))).toBe(true);
  });

  it("settles a laid-out document without an undo step, unless it was edited meanwhile", () => {
    const s = start();
    const laid = withPositions(s.doc, "main", [{ id: "end", x: 0, y: 300 }]);
    const settled = run(s, { type: "settle", from: s.doc, doc: laid });
    expect(settled.doc).toBe(laid);
    expect(settled.past).toHaveLength(0);
    expect(isDirty(settled)).toBe(false);
    const edited = run(s, setSeconds(1));
    expect(run(edited, { type: "settle", from: s.doc, doc: laid })).toBe(edited);
  });

  it("loading starts the history again", () => {
    const s = run(start(), setSeconds(1), setSeconds(2), { type: "load", doc: emptyProgram("q", "ur5_bin") });
    expect(s.past).toHaveLength(0);
    expect(s.future).toHaveLength(0);
    expect(s.doc.name).toBe("q");
  });
});
