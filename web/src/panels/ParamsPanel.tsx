// The side panel's upper part: the selected node's label, parameters and comment, or, with no
// single node selected, the program's own settings. Typing in one field is one undo step.
import { ParamForm } from "../ParamForm";
import { withParams, withRoutine } from "../state/program";
import type { CellInfo, ReachResponse, SelectRequest } from "../generated/api";
import type { Json, NodeTypeInfo, ProgramDoc, ProgramNode } from "../types";
import { ProgramPanel } from "./ProgramPanel";

export function ParamsPanel(props: {
  program: ProgramDoc;
  routine: string;
  node: ProgramNode | undefined;
  info: NodeTypeInfo | undefined;
  cells: CellInfo[];
  selectedCount: number;
  choices: Record<string, string[]>;
  onEdit: (update: (doc: ProgramDoc) => ProgramDoc, group?: string) => void;
  onGestureEnd: () => void;
  onTeach: (kind: "pose" | "joints", path: string[]) => void;
  onFocusPose: (path: string[], kind: "pose" | "joints") => void;
  /** What the 3D view edits for the node: its target, and the variable that holds it, if any. */
  selection?: SelectRequest;
  /** Asks whether the robot reaches a pose of the node (shown next to the pose). */
  reach?: (path: string[], value: Json) => Promise<ReachResponse>;
}) {
  const { node, info, routine, onEdit } = props;
  const setField = (id: string, field: "label" | "comment", value: string) =>
    onEdit(
      (doc) =>
        withRoutine(doc, routine, (r) => {
          const n = r.nodes.find((x) => x.id === id);
          if (n) n[field] = value || undefined;
        }),
      `${field}:${routine}/${id}`,
    );
  return (
    <section className="params" data-testid="params" onBlur={props.onGestureEnd}>
      {node ? (
        <>
          <h3>
            {info?.title ?? node.type} <span className="muted">{node.id}</span>
          </h3>
          {info?.doc && <p className="doc">{info.doc}</p>}
          <div className="field">
            <span className="field-name">label</span>
            <input data-testid="node-label" value={node.label ?? ""} onChange={(e) => setField(node.id, "label", e.target.value)} />
          </div>
          {info ? (
            <ParamForm
              key={`${routine}/${node.id}`}
              schema={info.params_schema}
              params={(node.params ?? {}) as Record<string, Json>}
              onChange={(p, field) => onEdit((doc) => withParams(doc, routine, node.id, p), `param:${routine}/${node.id}/${field}`)}
              onTeach={props.onTeach}
              onFocusPose={props.onFocusPose}
              reach={props.reach}
              choices={props.choices}
              variableTarget={
                props.selection?.variable && props.selection.param
                  ? {
                      param: props.selection.param,
                      variable: props.selection.variable,
                      value: (props.selection.value ?? null) as Json,
                      onChange: (v) => {
                        const name = props.selection?.variable;
                        if (name) onEdit((doc) => ({ ...doc, variables: { ...(doc.variables ?? {}), [name]: (v ?? null) as Json } }), `variable:${name}`);
                      },
                    }
                  : null
              }
            />
          ) : (
            <div className="error">Unknown node type {node.type}.</div>
          )}
          <div className="field">
            <span className="field-name">comment</span>
            <textarea data-testid="node-comment" value={node.comment ?? ""} onChange={(e) => setField(node.id, "comment", e.target.value)} />
          </div>
        </>
      ) : (
        <ProgramPanel program={props.program} cells={props.cells} routine={routine} selectedCount={props.selectedCount} onEdit={onEdit} />
      )}
    </section>
  );
}
