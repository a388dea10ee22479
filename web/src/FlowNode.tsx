// How one program node looks on the canvas: title, type and id, key parameters, one handle per
// out-port (labelled) and the in-handle on top.
import { Handle, Position, type Node, type NodeProps } from "@xyflow/react";
import { memo } from "react";
import type { Diagnostic } from "./generated/api";
import type { CatalogPort } from "./types";

export interface FlowNodeData extends Record<string, unknown> {
  type: string;
  title: string;
  label?: string;
  family: string;
  ports: CatalogPort[];
  entry: boolean;
  unknown: boolean;
  diagnostics: Diagnostic[];
  state: "" | "active" | "preplan" | "failed" | "visited";
  summary: string[];
}

export type KiloNode = Node<FlowNodeData, "kilo">;

function FlowNodeView({ id, data, selected }: NodeProps<KiloNode>) {
  const errs = data.diagnostics.filter((d) => d.severity === "error");
  const warns = data.diagnostics.filter((d) => d.severity !== "error");
  const nodeLevel = data.diagnostics.filter((d) => !d.port);
  const cls = [
    "kilo-node",
    `fam-${data.family || "other"}`,
    selected ? "selected" : "",
    errs.length ? "has-error" : warns.length ? "has-warning" : "",
    data.state ? `state-${data.state}` : "",
    data.unknown ? "unknown" : "",
  ].join(" ");
  return (
    <div className={cls} data-testid={`node-${id}`} data-node-id={id} data-state={data.state} data-diagnostics={data.diagnostics.length} title={data.diagnostics.map((d) => d.message).join("\n")}>
      {!data.entry && <Handle type="target" position={Position.Top} id="in" className="in-handle" data-testid={`in-${id}`} />}
      <div className="kilo-node-head">
        <span className="kilo-node-title" title={data.label || data.title}>{data.label || data.title}</span>
        {data.state === "preplan" && <span className="badge preplan">pre-plan</span>}
        {data.state === "active" && <span className="badge active">running</span>}
        {data.state === "failed" && <span className="badge failed">failed</span>}
      </div>
      <div className="kilo-node-sub" title={`${data.type} · ${id}`}>
        {data.label && data.label !== data.title ? `${data.title} · ` : ""}
        {id}
      </div>
      {data.summary.length > 0 && (
        <div className="kilo-node-summary">
          {data.summary.map((l, i) => (
            <div key={i}>{l}</div>
          ))}
        </div>
      )}
      {nodeLevel.length > 0 && (
        <div className="kilo-node-diag" data-testid={`node-diag-${id}`}>
          {nodeLevel[0].message}
        </div>
      )}
      <div className="kilo-ports">
        {data.ports.map((p) => {
          const bad = data.diagnostics.some((d) => d.port === p.name);
          return (
            <div key={p.name} className={`kilo-port ${p.exception ? "exception" : ""} ${bad ? "bad" : ""}`} data-testid={`port-${id}-${p.name}`}>
              <span>{p.name}</span>
              <Handle type="source" position={Position.Bottom} id={p.name} className={`out-handle ${p.exception ? "exception" : ""} ${bad ? "bad" : ""}`} data-testid={`handle-${id}-${p.name}`} />
            </div>
          );
        })}
      </div>
    </div>
  );
}

export const FlowNode = memo(FlowNodeView);
