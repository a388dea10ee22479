// Cycle-time statistics above the timeline: per plan-routine, its cycles, median and p95 cycle
// time, rate per hour, pre-planning hits and mean wait.
import { useMemo } from "react";
import { cycleStats } from "../cycles";
import type { PlanRow } from "../Timeline";

const s = (v: number | null, digits = 2) => (v === null ? "—" : `${v.toFixed(digits)} s`);

export function CycleStatsTable(props: { rows: PlanRow[] }) {
  const stats = useMemo(() => cycleStats(props.rows), [props.rows]);
  if (!stats.length) return null;
  return (
    <table className="cycle-stats" data-testid="cycle-stats">
      <thead>
        <tr>
          <th>plan-routine</th>
          <th title="invocations that started executing">runs</th>
          <th title="from one invocation's start of execution to the next">cycle median</th>
          <th>p95</th>
          <th>min – max</th>
          <th title="at the median cycle">per hour</th>
          <th title="the plan was ready when the robot got there">hits</th>
          <th title="mean time the robot waited for a plan">wait</th>
        </tr>
      </thead>
      <tbody>
        {stats.map((c) => (
          <tr key={c.routine} data-testid={`cycle-stats-${c.routine}`} data-cycles={c.cycles.length}>
            <td>{c.routine}</td>
            <td>{c.invocations}</td>
            <td data-testid="cycle-median">{s(c.median)}</td>
            <td>{s(c.p95)}</td>
            <td>{c.min === null ? "—" : `${c.min.toFixed(2)} – ${c.max!.toFixed(2)} s`}</td>
            <td>{c.perHour === null ? "—" : Math.round(c.perHour)}</td>
            <td>{c.hitRate === null ? "—" : `${Math.round(100 * c.hitRate)} %`}</td>
            <td>{s(c.meanWait, 3)}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}
