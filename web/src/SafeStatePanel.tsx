/** What a stopped or failed run drove to the cell's safe state (run result `safe_state`). */

/** One action of the run result's `safe_state` list (docs/services.md §7). */
export interface SafeStateAction {
  device: string;
  action: string;
  ok: boolean;
  error: string | null;
}

function actions(result: Record<string, unknown> | null): SafeStateAction[] {
  const list = result?.safe_state;
  return Array.isArray(list) ? (list as SafeStateAction[]) : [];
}

export function SafeStatePanel({ result }: { result: Record<string, unknown> | null }) {
  const list = actions(result);
  if (!list.length) return null;
  return (
    <div className="safe-state" data-testid="safe-state">
      <div className="muted">Safe state after the run</div>
      <ul>
        {list.map((a, i) => (
          <li key={i} className={a.ok ? "safe-ok" : "safe-error"} data-testid="safe-state-item">
            {a.device}: {a.action} — {a.ok ? "ok" : a.error ?? "failed"}
          </li>
        ))}
      </ul>
    </div>
  );
}
