// New: start an empty program on a chosen cell, or from a template — one of the shipped
// applications (GET /api/templates), which opens ready to run on its cell.
import { useEffect, useState } from "react";
import "./NewDialog.css";
import { api } from "../api";
import type { CellInfo, Program, TemplateInfo } from "../generated/api";

/** What New opens: an empty program on `cell`, or a template's program. */
export type NewChoice = { kind: "empty"; cell: string } | { kind: "template"; template: TemplateInfo; program: Program };

export function NewDialog(props: { cell: string; cells: CellInfo[]; onChoose: (c: NewChoice) => void; onCancel: () => void }) {
  const [templates, setTemplates] = useState<TemplateInfo[] | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [cell, setCell] = useState(props.cell);
  const [opening, setOpening] = useState<string | null>(null);
  useEffect(() => {
    let cancelled = false;
    api
      .templates()
      .then((t) => !cancelled && setTemplates(t.templates))
      .catch((e: Error) => !cancelled && setError(`cannot list the templates: ${e.message}`));
    return () => {
      cancelled = true;
    };
  }, []);
  useEffect(() => {
    const esc = (e: KeyboardEvent) => e.key === "Escape" && props.onCancel();
    window.addEventListener("keydown", esc);
    return () => window.removeEventListener("keydown", esc);
  }, [props]);
  const open = (t: TemplateInfo) => {
    setOpening(t.name);
    api
      .template(t.name)
      .then((s) => props.onChoose({ kind: "template", template: t, program: s.program }))
      .catch((e: Error) => {
        setOpening(null);
        setError(`cannot open template ${t.title}: ${e.message}`);
      });
  };
  const usable = props.cells.filter((c) => !c.error);
  return (
    <div className="new-dialog" data-testid="new-dialog" role="dialog" aria-label="New program">
      <div className="new-head">
        <b>New program</b>
        <button className="link" data-testid="new-cancel" onClick={props.onCancel} title="Keep the program open now (Esc)">
          cancel
        </button>
      </div>
      <div className="new-row">
        <button data-testid="new-empty" onClick={() => props.onChoose({ kind: "empty", cell })}>
          Empty program
        </button>
        <span className="muted">on cell</span>
        <select data-testid="new-empty-cell" value={cell} onChange={(e) => setCell(e.target.value)}>
          {!usable.some((c) => c.name === cell) && <option value={cell}>{cell}</option>}
          {usable.map((c) => (
            <option key={`${c.source}/${c.name}`} value={c.name} title={c.description}>
              {c.name}
            </option>
          ))}
        </select>
      </div>
      <div className="muted">Or start from an application, ready to run on its cell:</div>
      {error && <div className="error" data-testid="new-error">{error}</div>}
      {!templates && !error && <div className="muted">loading templates…</div>}
      <ul className="new-templates" data-testid="new-templates">
        {(templates ?? []).map((t) => (
          <li key={t.name}>
            <button
              data-testid={`new-template-${t.name}`}
              disabled={!!t.error || opening !== null}
              title={t.error ?? `Open ${t.title} as a new program`}
              onClick={() => open(t)}
            >
              <span className="new-title">{t.title}</span>
              <span className="new-desc">{t.error ?? t.description}</span>
              <span className="new-where muted">
                cell {t.cell}
                {t.scene ? ` · scene ${t.scene}` : ""}
              </span>
            </button>
          </li>
        ))}
      </ul>
    </div>
  );
}
