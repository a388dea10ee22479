// A chart of the plan-routine invocations of a run: planning time, waiting time, hit or miss.
// It fills the width of its panel; a bar too short to see is drawn at a minimum width, and every
// row tells its times on hover.
import { useLayoutEffect, useRef, useState } from "react";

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

/** Narrowest bar drawn, px: a plan of a few milliseconds in a run of minutes stays visible. */
export const MIN_BAR_PX = 5;
/** Narrowest chart, px (a panel narrower than this scrolls). */
const MIN_WIDTH = 360;

const span = (a: number, b: number) => `${a.toFixed(2)}–${b.toFixed(2)} s (${(b - a).toFixed(3)} s)`;

/** What a row says on hover: each phase with its start, end and length, and the outcome. */
export function rowTimes(r: PlanRow, now: number): string {
  const parts = [`${r.routine} #${r.invocation}${r.preplanned ? ", planned ahead by the pre-planner" : r.preplanned === false ? ", planned on demand" : ""}`];
  if (r.planStart !== undefined) parts.push(`planning ${span(r.planStart, r.planEnd ?? now)}${r.planEnd === undefined ? ", going on" : ""}`);
  if (r.waitStart !== undefined) parts.push(`waiting ${span(r.waitStart, r.waitEnd ?? now)}${r.waitEnd === undefined ? ", going on" : ""}`);
  if (r.result === "failed") parts.push(`no plan${r.failure ? `: ${r.failure}` : ""}`);
  if (r.hit !== undefined && r.hit !== null) parts.push(r.hit ? "hit: the plan was ready when the robot got there" : "miss: the robot waited for the plan");
  return parts.join("\n");
}

/** `cursor`: a replay's moment, drawn as a line; `span`: the whole run's length (the axis). */
export function Timeline(props: { rows: PlanRow[]; now: number; cursor?: number; span?: number }) {
  const { rows } = props;
  const box = useRef<HTMLDivElement | null>(null);
  const [width, setWidth] = useState(0);
  useLayoutEffect(() => {
    const el = box.current;
    if (!el) return;
    const measure = () => setWidth(el.clientWidth);
    measure();
    const ro = new ResizeObserver(measure);
    ro.observe(el);
    return () => ro.disconnect();
  }, []);
  const end = Math.max(props.span ?? 0, props.now, ...rows.flatMap((r) => [r.planEnd ?? 0, r.waitEnd ?? 0, r.planStart ?? 0]), 0.001);
  const W = Math.max(MIN_WIDTH, width);
  const rowH = 18;
  const left = 130;
  const right = 80; // room for "no plan" and "hit"/"miss"
  const x = (t: number) => left + (t / end) * (W - left - right);
  const bar = (a: number, b: number) => {
    // A short bar keeps its start and grows to the right; at the end of the axis it grows left.
    const w = Math.max(MIN_BAR_PX, x(b) - x(a));
    return { x: Math.min(x(a), W - right - w), width: w };
  };
  return (
    <div ref={box} className="timeline-box" data-testid="timeline-box">
      {rows.length === 0 ? (
        <div className="muted">No plan-routine has been invoked yet.</div>
      ) : (
        <svg data-testid="timeline" width={W} height={rows.length * rowH + 24} className="timeline">
          {rows.map((r, i) => {
            const y = i * rowH + 4;
            const ps = r.planStart, pe = r.planEnd ?? (r.planStart !== undefined ? props.now : undefined);
            const ws = r.waitStart, we = r.waitEnd ?? (r.waitStart !== undefined ? props.now : undefined);
            const times = rowTimes(r, props.now);
            return (
              <g key={r.key} data-testid="timeline-row" data-times={times}>
                {/* The whole row answers the hover, not only its bars. */}
                <rect x={0} y={y} width={W} height={rowH} className="tl-hover"><title>{times}</title></rect>
                <text x={4} y={y + 12} className="tl-label">
                  {r.routine} #{r.invocation}
                  {r.preplanned ? " ⟳" : ""}
                  <title>{times}</title>
                </text>
                {ps !== undefined && pe !== undefined && <rect {...bar(ps, pe)} y={y + 2} height={7} className="tl-plan" data-testid="tl-plan"><title>{times}</title></rect>}
                {ws !== undefined && we !== undefined && <rect {...bar(ws, we)} y={y + 9} height={7} className="tl-wait" data-testid="tl-wait"><title>{times}</title></rect>}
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
          {props.cursor !== undefined && (
            <line data-testid="timeline-cursor" data-t={props.cursor.toFixed(3)} x1={x(props.cursor)} x2={x(props.cursor)} y1={0} y2={rows.length * rowH + 6} className="tl-cursor" />
          )}
          <text x={left} y={rows.length * rowH + 20} className="tl-axis">0 s</text>
          <text x={W - right} y={rows.length * rowH + 20} textAnchor="end" className="tl-axis">{end.toFixed(1)} s</text>
          <g transform={`translate(${left + 60}, ${rows.length * rowH + 12})`}>
            <rect width={10} height={7} className="tl-plan" />
            <text x={14} y={7} className="tl-axis">planning</text>
            <rect x={80} width={10} height={7} className="tl-wait" />
            <text x={94} y={7} className="tl-axis">waiting</text>
          </g>
        </svg>
      )}
    </div>
  );
}
