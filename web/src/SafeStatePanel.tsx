/** What a stopped or failed run drove to the cell's safe state (run result `safe_state`). */

import type { RunResult, SafeStateAction } from "./generated/api";

function actions(result: RunResult | null): SafeStateAction[] {
  const list = result?.safe_state;
  return Array.isArray(list) ? list : [];
}

export function SafeStatePanel({ result }: { result: RunResult | null }) {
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
