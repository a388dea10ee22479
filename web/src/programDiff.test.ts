import { describe, expect, it } from "vitest";
import { diffPrograms, diffWhere } from "./programDiff";
import { emptyProgram, type ProgramDoc } from "./types";

const base = (): ProgramDoc => {
  const p = emptyProgram("p", "ur5_bin");
  p.variables = { count: 0 };
  p.routines[0].nodes.splice(1, 0, { id: "wait", type: "Wait", params: { seconds: 1, trajectory: { speed: 0.5 } }, position: [0, 100] });
  p.routines[0].edges = [
    { from: "entry", port: "next", to: "wait" },
    { from: "wait", port: "next", to: "end" },
  ];
  return p;
};

describe("diffPrograms", () => {
  it("finds nothing between equal programs", () => {
    expect(diffPrograms(base(), base())).toEqual([]);
  });

  it("names each parameter, node, wire, variable and routine that differs", () => {
    const a = base();
    const b = base();
    const w = b.routines[0].nodes[1];
    w.params = { seconds: 2, trajectory: { speed: 0.8 } };
    w.label = "Pause";
    b.routines[0].nodes.push({ id: "log", type: "Log", params: { message: "hi" } });
    b.routines[0].edges[1] = { from: "wait", port: "next", to: "log" };
    b.variables = { count: 1, slot: 0 };
    b.routines.push({ name: "pick", kind: "plan", nodes: [], edges: [] });
    b.cell = "ur5_pallet";
    const d = diffPrograms(a, b);
    const lines = d.map((x) => [diffWhere(x), x.a ?? "—", x.b ?? "—"]);
    expect(lines).toEqual([
      ["cell", "ur5_bin", "ur5_pallet"],
      ["variable count", "0", "1"],
      ["variable slot", "—", "0"],
      ["main / wait: label", '""', '"Pause"'],
      ["main / wait: seconds", "1", "2"],
      ["main / wait: trajectory.speed", "0.5", "0.8"],
      ["main / node log (Log)", "—", "Log"],
      ["main: wire wait.next → end", "wired", "—"],
      ["main: wire wait.next → log", "—", "wired"],
      ["routine pick", "—", "plan-routine, 0 nodes"],
    ]);
  });

  it("tells a moved card apart from a changed one", () => {
    const a = base();
    const b = base();
    b.routines[0].nodes[1].position = [40, 100];
    expect(diffPrograms(a, b)).toEqual([{ kind: "position", routine: "main", node: "wait", name: "position", a: "[0,100]", b: "[40,100]" }]);
  });

  it("compares what else the program holds, key by key", () => {
    const a = base();
    const b = { ...base(), description: "two parts" } as ProgramDoc;
    expect(diffPrograms(a, b).map(diffWhere)).toEqual(["description"]);
  });
});
