// A chart of the plan-routine invocations of a run: planning time, waiting time, hit or miss.

export interface PlanRow {
  key: string;
  routine: string;
  invocation: number;
  planStart?: number;
  planEnd?: number;
  waitStart?: number;
  waitEnd?: number;
  hit?: boolean | null;
  preplanned?: boolean | null;
  result?: string;
  failure?: string;
}

export function Timeline(props: { rows: PlanRow[]; now: number }) {
  const { rows } = props;
  if (rows.length === 0) return <div className="muted">No plan-routine has been invoked yet.</div>;
  const end = Math.max(props.now, ...rows.flatMap((r) => [r.planEnd ?? 0, r.waitEnd ?? 0, r.planStart ?? 0]), 0.001);
  const W = 560;
  const rowH = 18;
  const left = 130;
  const x = (t: number) => left + (t / end) * (W - left - 10);
  return (
    <svg data-testid="timeline" width={W} height={rows.length * rowH + 24} className="timeline">
      {rows.map((r, i) => {
        const y = i * rowH + 4;
        const ps = r.planStart, pe = r.planEnd ?? (r.planStart !== undefined ? props.now : undefined);
        const ws = r.waitStart, we = r.waitEnd ?? (r.waitStart !== undefined ? props.now : undefined);
        return (
          <g key={r.key} data-testid="timeline-row">
            <text x={4} y={y + 12} className="tl-label">
              {r.routine} #{r.invocation}
              {r.preplanned ? " ⟳" : ""}
              <title>{r.failure ? `no plan: ${r.failure}` : r.preplanned ? "planned ahead by the pre-planner" : "planned on demand"}</title>
            </text>
            {ps !== undefined && pe !== undefined && <rect x={x(ps)} y={y + 2} width={Math.max(2, x(pe) - x(ps))} height={7} className="tl-plan"><title>planning {(pe - ps).toFixed(3)} s</title></rect>}
            {ws !== undefined && we !== undefined && <rect x={x(ws)} y={y + 9} width={Math.max(2, x(we) - x(ws))} height={7} className="tl-wait"><title>waiting {(we - ws).toFixed(3)} s</title></rect>}
            {r.result === "failed" && (
              <text x={W - 40} y={y + 12} textAnchor="end" className="tl-miss">no plan</text>
            )}
            {r.hit !== undefined && r.hit !== null && (
              <text x={W - 6} y={y + 12} textAnchor="end" className={r.hit ? "tl-hit" : "tl-miss"}>
                {r.hit ? "hit" : "miss"}
              </text>
            )}
          </g>
        );
      })}
      <text x={left} y={rows.length * rowH + 20} className="tl-axis">0 s</text>
      <text x={W - 10} y={rows.length * rowH + 20} textAnchor="end" className="tl-axis">{end.toFixed(1)} s</text>
      <g transform={`translate(${left + 60}, ${rows.length * rowH + 12})`}>
        <rect width={10} height={7} className="tl-plan" />
        <text x={14} y={7} className="tl-axis">planning</text>
        <rect x={80} width={10} height={7} className="tl-wait" />
        <text x={94} y={7} className="tl-axis">waiting</text>
      </g>
    </svg>
  );
}
