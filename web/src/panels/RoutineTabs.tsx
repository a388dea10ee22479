// The program's routines as tabs over the canvas: open one, add one, delete one.
import { useState } from "react";
import type { Diagnostic } from "../generated/api";
import type { ProgramDoc } from "../types";

export function RoutineTabs(props: {
  program: ProgramDoc;
  active: string | undefined;
  diagnostics: Diagnostic[];
  follow: boolean;
  /** The routine a failed run failed in (its tab is marked), if any. */
  failedRoutine?: string | null;
  onFollow: (v: boolean) => void;
  onOpen: (name: string) => void;
  onAdd: (name: string, kind: "routine" | "plan") => boolean;
  onRemove: (name: string) => void;
}) {
  const [name, setName] = useState("");
  const add = (kind: "routine" | "plan") => {
    if (props.onAdd(name.trim(), kind)) setName("");
  };
  return (
    <div className="tabs" data-testid="routine-tabs">
      {props.program.routines.map((r) => (
        <div key={r.name} className={`tab ${r.name === props.active ? "active" : ""} ${r.kind} ${r.name === props.failedRoutine ? "run-failed" : ""}`} data-testid={`tab-${r.name}`} data-run-failed={r.name === props.failedRoutine ? "1" : undefined} title={r.name === props.failedRoutine ? "The run failed in this routine" : undefined} onClick={() => props.onOpen(r.name)}>
          {r.kind === "plan" ? "⚙ " : ""}
          {r.name}
          {props.diagnostics.some((d) => d.routine === r.name && d.severity === "error") && <span className="dot" />}
          {r.name !== "main" && (
            <span className="close" title="delete routine" onClick={(e) => { e.stopPropagation(); props.onRemove(r.name); }}>×</span>
          )}
        </div>
      ))}
      <input data-testid="new-routine-name" placeholder="new routine" value={name} onChange={(e) => setName(e.target.value)} />
      <button data-testid="add-routine" onClick={() => add("routine")}>+ routine</button>
      <button data-testid="add-plan-routine" onClick={() => add("plan")}>+ plan-routine</button>
      <label className="follow"><input type="checkbox" checked={props.follow} onChange={(e) => props.onFollow(e.target.checked)} /> follow run</label>
    </div>
  );
}
