// The program's own settings: its cell, the plan budget of the open plan-routine, its variables.
import type { CellInfo } from "../generated/api";
import type { Json, ProgramDoc } from "../types";
import { VariablesForm } from "./VariablesForm";

export function ProgramPanel(props: {
  program: ProgramDoc;
  cells: CellInfo[];
  routine: string;
  selectedCount: number;
  onEdit: (update: (doc: ProgramDoc) => ProgramDoc, group?: string) => void;
}) {
  const { program } = props;
  const cell = props.cells.find((c) => c.name === program.cell);
  const sources = [...new Set(props.cells.map((c) => c.source))];
  const routine = program.routines.find((r) => r.name === props.routine);
  const budget = typeof routine?.plan_budget_s === "number" ? routine.plan_budget_s : undefined;
  const setBudget = (v: number | undefined) =>
    props.onEdit((doc) => ({
      ...doc,
      routines: doc.routines.map((r) => {
        if (r.name !== props.routine) return r;
        const { plan_budget_s: _old, ...rest } = r;
        void _old;
        return v === undefined ? rest : { ...rest, plan_budget_s: v };
      }) as ProgramDoc["routines"],
    }), `budget:${props.routine}`);
  return (
    <div data-testid="program-panel">
      <h3>Program</h3>
      {props.selectedCount > 1 && <p className="muted">{props.selectedCount} nodes selected.</p>}
      <div className="field">
        <span className="field-name">cell</span>
        <select data-testid="program-cell" value={program.cell} onChange={(e) => props.onEdit((doc) => ({ ...doc, cell: e.target.value }))}>
          {!cell && <option value={program.cell}>{program.cell}</option>}
          {sources.map((src) => (
            <optgroup key={src} label={src === "shipped" ? "shipped" : src === "workspace" ? "workspace" : src}>
              {props.cells
                .filter((c) => c.source === src)
                .map((c) => (
                  <option key={`${src}/${c.name}`} value={c.name} disabled={!!c.error && c.name !== program.cell} title={c.error ?? c.description}>
                    {c.name}
                    {c.error ? " (cannot be used)" : ""}
                  </option>
                ))}
            </optgroup>
          ))}
        </select>
        <div className="help" data-testid="program-cell-help">
          {cell ? `${cell.description} — ${cell.source === "shipped" ? "shipped" : cell.source === "workspace" ? "from the workspace" : `from ${cell.source}`}` : ""}
          {cell?.error && <div className="error">{cell.error}</div>}
        </div>
      </div>
      {routine?.kind === "plan" && (
        <div className="field">
          <span className="field-name" title="Time the planner may take for one invocation of this plan-routine">
            plan budget of {routine.name} (s)
          </span>
          <input
            type="number"
            data-testid="plan-budget"
            min={0}
            step="any"
            value={budget ?? ""}
            placeholder="10"
            onChange={(e) => {
              const v = parseFloat(e.target.value);
              setBudget(e.target.value === "" || Number.isNaN(v) ? undefined : v);
            }}
          />
          <div className="help">Time the planner may take for one invocation of this plan-routine (`plan_budget_s`); empty: the default, 10 s. A plan not found in time leaves through PlanFailure.</div>
        </div>
      )}
      <div className="field">
        <span className="field-name" title="User variables and their initial values (the program's `variables`)">variables</span>
        <VariablesForm variables={(program.variables ?? {}) as Record<string, Json>} frames={cell?.frames} onChange={(v) => props.onEdit((doc) => ({ ...doc, variables: v }), "variables")} />
        <div className="help">User variables and their initial values: a name, a type and the value a run starts with. Nodes read them and set them (Set variable, counters).</div>
      </div>
      <p className="muted">Select a node to edit its parameters. Drag nodes from the palette; connect an out-port (bottom) to a node's in-port (top). Red ports and dashed red edges are exceptions; purple edges loop back up. Layout (L) arranges the routine, Fit (F) shows it. Drag the panels' edges to resize them.</p>
    </div>
  );
}
