// The History panel: the saved versions of the open program (the current one and those kept),
// each with when it was replaced and its size; *Compare* shows what differs from the program in
// the editor, *Restore* makes a kept version current again (saved as a new revision).
import { useCallback, useEffect, useState } from "react";
import { api, ApiError } from "../api";
import type { History, StoredProgram } from "../generated/api";
import { diffPrograms, type DiffItem } from "../programDiff";
import { editorProgram, type ProgramDoc } from "../types";
import { ProgramDiff } from "./ProgramDiff";

const when = (t: number) => new Date(t * 1000).toLocaleString(undefined, { day: "numeric", month: "short", hour: "2-digit", minute: "2-digit", second: "2-digit" });
const kb = (n: number) => (n < 1024 ? `${n} B` : `${(n / 1024).toFixed(1)} kB`);

export function HistoryPanel(props: {
  shown: boolean;
  /** The stored program open in the editor (null: not saved yet). */
  name: string | null;
  /** Its revision as the editor knows it. */
  revision: number;
  /** The program in the editor (what a version is compared with). */
  doc: ProgramDoc;
  dirty: boolean;
  onRestored: (s: StoredProgram) => void;
  onClose: () => void;
  onMessage: (kind: "info" | "error", text: string) => void;
}) {
  const { shown, name, revision, doc, onMessage } = props;
  const [history, setHistory] = useState<History | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [compared, setCompared] = useState<{ revision: number; items: DiffItem[] } | null>(null);
  const [busy, setBusy] = useState(false);

  const refresh = useCallback(() => {
    if (!name) return;
    setError(null);
    api
      .history(name)
      .then(setHistory)
      .catch((e: Error) => setError(e.message));
  }, [name]);
  useEffect(() => {
    setCompared(null);
    setHistory(null);
    if (shown) refresh();
  }, [shown, revision, refresh]);

  const compare = async (rev: number) => {
    if (!name) return;
    if (compared?.revision === rev) return setCompared(null);
    try {
      const s = await api.version(name, rev);
      setCompared({ revision: rev, items: diffPrograms(editorProgram(s.program), doc) });
    } catch (e) {
      onMessage("error", `cannot read revision ${rev} of ${name}: ${(e as Error).message}`);
    }
  };
  const restore = async (rev: number) => {
    if (!name) return;
    const ask = props.dirty
      ? `Restore revision ${rev} of ${name}? Your unsaved changes are lost (revision ${revision} stays in the history).`
      : `Restore revision ${rev} of ${name}? It is saved as a new revision; revision ${revision} stays in the history.`;
    if (!window.confirm(ask)) return;
    setBusy(true);
    try {
      const s = await api.restore(name, rev, revision);
      props.onRestored(s);
      onMessage("info", `restored revision ${rev} of ${s.name} as revision ${s.revision}`);
    } catch (e) {
      const err = e as ApiError;
      onMessage("error", err.status === 409 ? `not restored: ${err.message}; the list shows the versions as they are now` : `not restored: ${err.message}`);
      refresh();
    } finally {
      setBusy(false);
    }
  };

  return (
    <section className="history" data-testid="history-panel" hidden={!shown}>
      <div className="history-head">
        <b>History</b>
        <span className="muted">{name ? `${name}, saved versions` : "not saved yet"}</span>
        <button className="history-close" data-testid="history-close" onClick={props.onClose} title="Close">✕</button>
      </div>
      <div className="history-body">
        {!name && <div className="muted">Save the program: every save keeps the version it replaces.</div>}
        {error && <div className="error">{error}</div>}
        {name && history && (
          <table className="history-table">
            <thead>
              <tr>
                <th>revision</th>
                <th title="When this version was replaced by the next save">replaced</th>
                <th>size</th>
                <th />
              </tr>
            </thead>
            <tbody>
              <tr data-testid="history-current" data-revision={history.revision}>
                <td>{history.revision}</td>
                <td colSpan={2}>current{props.dirty ? " (the editor has unsaved changes)" : ""}</td>
                <td>
                  <button data-testid={`history-compare-${history.revision}`} onClick={() => void compare(history.revision)} title="What differs from the program in the editor">
                    Compare
                  </button>
                </td>
              </tr>
              {history.versions.map((v) => (
                <tr key={v.revision} data-testid="history-item" data-revision={v.revision}>
                  <td>{v.revision}</td>
                  <td>{when(v.saved_at)}</td>
                  <td>{v.size ? kb(v.size) : ""}</td>
                  <td>
                    <button data-testid={`history-compare-${v.revision}`} className={compared?.revision === v.revision ? "active" : ""} onClick={() => void compare(v.revision)} title="What differs from the program in the editor">
                      Compare
                    </button>{" "}
                    <button data-testid={`history-restore-${v.revision}`} disabled={busy} onClick={() => void restore(v.revision)} title="Make this version current again (saved as a new revision)">
                      Restore
                    </button>
                  </td>
                </tr>
              ))}
              {history.versions.length === 0 && (
                <tr>
                  <td colSpan={4} className="muted">No earlier version yet: the next save keeps this one.</td>
                </tr>
              )}
            </tbody>
          </table>
        )}
        {compared && (
          <div className="history-compare">
            <div className="muted">Revision {compared.revision} → the program in the editor:</div>
            <ProgramDiff items={compared.items} aLabel={`revision ${compared.revision}`} bLabel="in the editor" testid="history-diff" />
          </div>
        )}
      </div>
    </section>
  );
}
