import { describe, expect, it } from "vitest";
import { hintOf, isJointsSchema } from "./ParamForm";
import { allowedIn } from "./panels/Palette";
import type { NodeTypeInfo } from "./types";

const type = (allowed_in: NodeTypeInfo["allowed_in"], motion = false) => ({ allowed_in, motion }) as NodeTypeInfo;

describe("allowedIn", () => {
  it("follows the catalog's allowed_in", () => {
    expect(allowedIn(type("any"), "routine")).toBe(true);
    expect(allowedIn(type("any"), "plan")).toBe(true);
    expect(allowedIn(type("plan"), "plan")).toBe(true);
    expect(allowedIn(type("plan"), "routine")).toBe(false);
    expect(allowedIn(type("routine"), "plan")).toBe(false);
    expect(allowedIn(type("entry"), "routine")).toBe(false);
  });
  it("lets a motion node stand alone in an ordinary routine", () => {
    expect(allowedIn(type("plan", true), "routine")).toBe(true);
    expect(allowedIn(type("plan", true), "plan")).toBe(true);
  });
});

describe("hintOf", () => {
  const numbers = { type: "array", items: { type: "number" } };
  it("reads the schema's x-widget and x-choices", () => {
    expect(hintOf({ type: "string", "x-choices": "routines" })).toEqual({ widget: undefined, choices: "routines" });
    expect(isJointsSchema({ ...numbers, "x-widget": "joints" }, {})).toBe(true);
    expect(hintOf({ type: "string", "x-choices": "cameras" }).choices).toBe("cameras");
  });
  it("never guesses from a parameter's name", () => {
    expect(isJointsSchema(numbers, {})).toBe(false);
    expect(hintOf({ type: "string" }).choices).toBeUndefined();
  });
});
