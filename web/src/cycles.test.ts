import { describe, expect, it } from "vitest";
import { cycleStats, quantile } from "./cycles";
import type { PlanRow } from "./Timeline";

const row = (invocation: number, waitStart: number, waitEnd: number, hit: boolean, routine = "pick"): PlanRow => ({
  key: `${routine}#${invocation}`, routine, invocation, waitStart, waitEnd, hit,
});

describe("cycleStats", () => {
  it("measures cycles between the starts of execution of one plan-routine", () => {
    const [c] = cycleStats([row(2, 10, 10, true), row(1, 0, 4, false), row(3, 16, 16, true), row(4, 22, 23, false)]);
    expect(c.invocations).toBe(4);
    expect(c.cycles).toEqual([6, 6, 7]);
    expect(c.median).toBe(6);
    expect(c.min).toBe(6);
    expect(c.max).toBe(7);
    expect(c.perHour).toBe(600);
    expect(c.hitRate).toBe(0.5);
    expect(c.meanWait).toBeCloseTo(5 / 4);
  });
  it("keeps routines apart and leaves out invocations that never started", () => {
    const stats = cycleStats([row(1, 0, 1, true, "a"), { key: "a#2", routine: "a", invocation: 2, planStart: 3 }, row(1, 0, 2, true, "b")]);
    expect(stats.map((c) => [c.routine, c.invocations, c.median])).toEqual([["a", 1, null], ["b", 1, null]]);
  });
});

describe("quantile", () => {
  it("interpolates", () => {
    expect(quantile([1, 2, 3, 4], 0.5)).toBe(2.5);
    expect(quantile([1, 2, 3, 4, 5], 0.95)).toBeCloseTo(4.8);
    expect(quantile([], 0.5)).toBeNull();
  });
});
