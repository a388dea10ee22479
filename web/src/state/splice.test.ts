import { describe, expect, it } from "vitest";
import type { ProgramDoc } from "../types";
import { isLoose, mainPort, withSplice, withWire } from "./program";

const doc = (): ProgramDoc =>
  ({
    name: "p",
    cell: "c",
    routines: [
      {
        name: "main",
        kind: "routine",
        nodes: [
          { id: "entry", type: "RoutineEntry" },
          { id: "wait", type: "Wait" },
          { id: "end", type: "RoutineExit" },
        ],
        edges: [{ from: "entry", port: "next", to: "end" }],
      },
    ],
  }) as unknown as ProgramDoc;

const edges = (d: ProgramDoc) => d.routines[0].edges.map((e) => `${e.from}.${e.port}->${e.to}`).sort();

describe("withSplice", () => {
  it("puts a loose node onto a wire", () => {
    expect(edges(withSplice(doc(), "main", "wait", { from: "entry", port: "next" }, "next"))).toEqual(["entry.next->wait", "wait.next->end"]);
  });
  it("leaves the program alone for a wired node, a missing wire or the node's own wire", () => {
    const wired = withWire(doc(), "main", "wait", "next", "end");
    expect(isLoose(wired.routines[0] as never, "wait")).toBe(false);
    expect(withSplice(wired, "main", "wait", { from: "entry", port: "next" }, "next")).toBe(wired);
    const d = doc();
    expect(withSplice(d, "main", "wait", { from: "entry", port: "other" }, "next")).toBe(d);
    expect(withSplice(d, "main", "end", { from: "entry", port: "next" }, "next")).toBe(d);
  });
});

describe("withWire", () => {
  it("replaces the wire a port had", () => {
    expect(edges(withWire(doc(), "main", "entry", "next", "wait"))).toEqual(["entry.next->wait"]);
  });
});

describe("mainPort", () => {
  it("is the first port that is not an exception port", () => {
    expect(mainPort([{ name: "Error", exception: true }, { name: "next", exception: false }])).toBe("next");
    expect(mainPort([{ name: "Error", exception: true }])).toBeUndefined();
  });
});
