import { describe, expect, it } from "vitest";
import type { NodeTypeInfo } from "../types";
import { quickMatches } from "./QuickAdd";

const t = (type: string, title: string, doc = "", family = "control") => ({ type, title, doc, family }) as NodeTypeInfo;
const types = [t("Wait", "Wait", "pause for some seconds"), t("Log", "Log", "write a message"), t("WaitForDI", "Wait for digital input", "", "services"), t("Branch", "Branch", "go one way or the other; wait-free")];

describe("quickMatches", () => {
  it("puts titles starting with the text first, then titles holding it, then the rest", () => {
    expect(quickMatches(types, "wait").map((x) => x.type)).toEqual(["Wait", "WaitForDI", "Branch"]);
  });
  it("matches the type name, the description and the family, case-insensitively", () => {
    expect(quickMatches(types, "MESSAGE").map((x) => x.type)).toEqual(["Log"]);
    expect(quickMatches(types, "services").map((x) => x.type)).toEqual(["WaitForDI"]);
  });
  it("offers everything (sorted by title, at most the limit) for no text", () => {
    expect(quickMatches(types, "", 3).map((x) => x.title)).toEqual(["Branch", "Log", "Wait"]);
  });
});
