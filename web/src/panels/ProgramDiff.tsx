// A table of what differs between two versions of a program (programDiff.ts): where, and the
// value in each. Cards that only moved are counted in one line, not listed.
import { diffWhere, type DiffItem } from "../programDiff";

export function ProgramDiff(props: { items: DiffItem[]; aLabel: string; bLabel: string; testid?: string; limit?: number }) {
  const { items, aLabel, bLabel } = props;
  const moved = items.filter((d) => d.kind === "position");
  const rest = items.filter((d) => d.kind !== "position");
  const limit = props.limit ?? 60;
  const testid = props.testid ?? "diff";
  if (items.length === 0) return <div className="muted" data-testid={testid} data-count={0}>No difference.</div>;
  return (
    <div className="diff" data-testid={testid} data-count={rest.length}>
      {rest.length > 0 && (
        <table className="diff-table">
          <thead>
            <tr>
              <th>where</th>
              <th>{aLabel}</th>
              <th>{bLabel}</th>
            </tr>
          </thead>
          <tbody>
            {rest.slice(0, limit).map((d, i) => (
              <tr key={i} data-testid={`${testid}-item`} data-kind={d.kind} data-node={d.node ?? ""} data-name={d.name}>
                <td>{diffWhere(d)}</td>
                <td className={d.a === undefined ? "diff-none" : ""}>{d.a ?? "—"}</td>
                <td className={d.b === undefined ? "diff-none" : ""}>{d.b ?? "—"}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {rest.length > limit && <div className="muted">… and {rest.length - limit} more differences</div>}
      {moved.length > 0 && (
        <div className="muted" data-testid={`${testid}-moved`}>
          {moved.length} {moved.length === 1 ? "card" : "cards"} only moved ({moved.map((d) => `${d.routine} / ${d.node}`).slice(0, 6).join(", ")}
          {moved.length > 6 ? ", …" : ""})
        </div>
      )}
    </div>
  );
}
