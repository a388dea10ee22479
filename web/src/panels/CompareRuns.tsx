// Two recorded runs side by side: the time of each step (each node entered; an invoking node's
// time is that of the routine it runs) in run A and run B, and the first step where they
// diverged (another node, or the same node left by another port).
import { useEffect, useMemo, useState } from "react";
import { api } from "../api";
import type { RunRecord } from "../generated/api";
import { compareRuns, labelsOf, loadRecord, stepTime, type Step } from "../state/replay";

/** Rows shown after the divergence (the table stops there; the rest is the same story). */
const AFTER = 30;
/** Rows shown at most. */
const MOST = 400;

const secs = (v: number | null) => (v === null ? "—" : v.toFixed(3));

export function CompareRuns(props: { a: string; b: string; labelOf: (routine: string, node: string) => string }) {
  const [records, setRecords] = useState<{ a: RunRecord; b: RunRecord } | null>(null);
  const [error, setError] = useState<string | null>(null);
  useEffect(() => {
    let gone = false;
    setRecords(null);
    setError(null);
    Promise.all([api.record(props.a), api.record(props.b)])
      .then(([a, b]) => {
        if (!gone) setRecords({ a: loadRecord(a, `the record of run ${props.a}`), b: loadRecord(b, `the record of run ${props.b}`) });
      })
      .catch((e: Error) => !gone && setError(e.message));
    return () => {
      gone = true;
    };
  }, [props.a, props.b]);
  // Nodes are named as the runs' own programs name them (the editor's program may be another).
  const labelOf = useMemo(() => labelsOf(records?.a.program, labelsOf(records?.b.program, props.labelOf)), [records, props.labelOf]);
  const cmp = useMemo(() => (records ? compareRuns(records.a, records.b, labelOf) : null), [records, labelOf]);
  if (error) return <div className="message error" data-testid="compare-error">cannot compare: {error}</div>;
  if (!cmp || !records) return <div className="muted">loading the two records…</div>;
  const d = cmp.divergence;
  const rows = Math.min(Math.max(cmp.a.length, cmp.b.length), d ? d.index + 1 + AFTER : MOST, MOST);
  const total = (steps: Step[]) => (steps.length ? Math.max(...steps.map((s) => s.end ?? s.start)) - steps[0].start : 0);
  const cell = (s: Step | undefined) =>
    s ? (
      <>
        <td>{labelOf(s.routine, s.node)}</td>
        <td className="num">{secs(stepTime(s))}</td>
        <td>{s.port ?? "—"}</td>
      </>
    ) : (
      <td colSpan={3} className="muted">ended</td>
    );
  return (
    <div className="compare" data-testid="compare">
      <div className={d ? "compare-divergence diverged" : "compare-divergence"} data-testid="compare-divergence" data-index={d ? d.index : ""} data-kind={d?.kind ?? "none"}>
        {d ? `Diverged at ${d.message}` : "The runs took the same steps, with the same outcomes."}
      </div>
      <div className="muted">
        run A {props.a} ({records.a.status}): {cmp.a.length} steps, {total(cmp.a).toFixed(2)} s · run B {props.b} ({records.b.status}): {cmp.b.length} steps, {total(cmp.b).toFixed(2)} s
      </div>
      <table className="compare-table" data-testid="compare-table">
        <thead>
          <tr>
            <th>step</th>
            <th>run A: node</th>
            <th>time (s)</th>
            <th>port</th>
            <th>run B: node</th>
            <th>time (s)</th>
            <th>port</th>
          </tr>
        </thead>
        <tbody>
          {Array.from({ length: rows }, (_, i) => (
            <tr key={i} data-testid="compare-row" data-index={i} className={d && i === d.index ? "diverged" : d && i > d.index ? "after" : ""}>
              <td className="num">{i + 1}</td>
              {cell(cmp.a[i])}
              {cell(cmp.b[i])}
            </tr>
          ))}
        </tbody>
      </table>
      {rows < Math.max(cmp.a.length, cmp.b.length) && <div className="muted">… {Math.max(cmp.a.length, cmp.b.length) - rows} more steps not shown</div>}
    </div>
  );
}
