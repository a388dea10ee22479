import { describe, expect, it } from "vitest";
import { convert, rowError, rowsOf, typeOf, varsOf, type VarRow } from "./VariablesForm";

const pose = { position: [0.1, 0, 0.05], orientation: [1, 0, 0, 0], frame: "tray" };

describe("variables as rows", () => {
  it("reads each value's type back from the program's variables, in order", () => {
    const rows = rowsOf({ n: 3, speed: 0.5, on: true, who: "me", at: pose, q: [0, 1, 2], none: null });
    expect(rows.map((r) => [r.name, r.type])).toEqual([
      ["n", "integer"], ["speed", "number"], ["on", "boolean"], ["who", "text"], ["at", "pose"], ["q", "list"], ["none", "list"],
    ]);
    // a type chosen in the form is kept while the value still fits it
    expect(rowsOf({ q: [0, 1, 2, 3, 4, 5] }, { q: "joints" })[0].type).toBe("joints");
    expect(rowsOf({ q: "text now" }, { q: "joints" })[0].type).toBe("text");
    expect(typeOf(pose)).toBe("pose");
  });

  it("keeps what it can of a value when the type changes", () => {
    expect(convert("2.5", "number")).toBe(2.5);
    expect(convert(2.6, "integer")).toBe(3);
    expect(convert("abc", "integer")).toBe(0);
    expect(convert(1, "boolean")).toBe(true);
    expect(convert(7, "text")).toBe("7");
    expect(convert(7, "pose")).toEqual({ position: [0, 0, 0], orientation: [1, 0, 0, 0] });
    expect(convert(pose, "pose")).toBe(pose);
    expect(convert([0.1, 0.2], "joints")).toEqual([0.1, 0.2]);
    expect(convert("x", "joints")).toEqual([0, 0, 0, 0, 0, 0]);
  });

  it("puts an error on a row with a bad name or value and leaves it out of the program", () => {
    const rows: VarRow[] = [
      { name: "count", type: "integer", value: 1 },
      { name: "2nd", type: "integer", value: 2 },
      { name: "count", type: "integer", value: 3 },
      { name: "jps", type: "list", value: [] },
      { name: "_x", type: "integer", value: 0 },
      { name: "", type: "integer", value: 0 },
      { name: "speed", type: "number", value: 0.5, text: "fast" },
      { name: "half", type: "integer", value: 0, text: "0.5" },
      { name: "pts", type: "list", value: [], text: "[1," },
      { name: "typing", type: "number", value: 1, text: "1." },
    ];
    expect(rows.map((_, i) => rowError(rows, i))).toEqual([
      null,
      "a name uses letters, digits and _, and starts with a letter",
      "count is there twice",
      "jps is kept by the runtime; choose another name",
      "names starting with _ are reserved",
      "give the variable a name",
      "not a number",
      "not a whole number",
      "not a JSON value",
      null,
    ]);
    expect(varsOf(rows)).toEqual({ count: 1, typing: 1 });
  });
});
