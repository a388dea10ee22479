// Cycle-time statistics of a run: a plan-routine's cycle is the time from one invocation's start
// of execution (its waiting ends: the robot starts the plan) to the next one's.
import type { PlanRow } from "./Timeline";

export interface CycleStats {
  routine: string;
  /** Invocations that started executing. */
  invocations: number;
  /** Cycle times, s, in order (one fewer than the invocations). */
  cycles: number[];
  median: number | null;
  p95: number | null;
  min: number | null;
  max: number | null;
  /** Invocations per hour at the median cycle. */
  perHour: number | null;
  /** Share of the invocations whose plan was ready when the robot got there (pre-planning hits). */
  hitRate: number | null;
  /** Mean time the robot waited for a plan, s. */
  meanWait: number | null;
}

/** The `q`-quantile (0..1) of sorted values, by linear interpolation. */
export function quantile(sorted: number[], q: number): number | null {
  if (!sorted.length) return null;
  const i = (sorted.length - 1) * q;
  const lo = Math.floor(i);
  const hi = Math.ceil(i);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (i - lo);
}

/** Per plan-routine, the cycle statistics of the rows of a run's timeline (routines in first-seen order). */
export function cycleStats(rows: PlanRow[]): CycleStats[] {
  const by = new Map<string, PlanRow[]>();
  for (const r of rows) by.set(r.routine, [...(by.get(r.routine) ?? []), r]);
  const out: CycleStats[] = [];
  for (const [routine, rs] of by) {
    const started = rs.filter((r) => r.waitEnd !== undefined).sort((a, b) => a.invocation - b.invocation);
    const cycles = started.slice(1).map((r, i) => r.waitEnd! - started[i].waitEnd!);
    const sorted = [...cycles].sort((a, b) => a - b);
    const median = quantile(sorted, 0.5);
    const judged = started.filter((r) => r.hit !== undefined && r.hit !== null);
    const waits = started.map((r) => r.waitEnd! - (r.waitStart ?? r.waitEnd!));
    out.push({
      routine,
      invocations: started.length,
      cycles,
      median,
      p95: quantile(sorted, 0.95),
      min: sorted.length ? sorted[0] : null,
      max: sorted.length ? sorted[sorted.length - 1] : null,
      perHour: median ? 3600 / median : null,
      hitRate: judged.length ? judged.filter((r) => r.hit).length / judged.length : null,
      meanWait: waits.length ? waits.reduce((a, b) => a + b, 0) / waits.length : null,
    });
  }
  return out;
}
