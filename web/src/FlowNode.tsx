// How one program node looks on the canvas: title, type and id, key parameters, one handle per
// out-port (labelled) and the in-handle on top. Its size does not depend on its diagnostics.
// A dot in its corner sets a breakpoint; after runs, an exception port no run has taken is marked.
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
  /** `failed_inside`: an invoke whose plan-routine failed (the node that failed is inside it). */
  state: "" | "active" | "paused" | "preplan" | "failed" | "failed_inside" | "visited";
  summary: string[];
  /** The run pauses before this node. */
  breakpoint: boolean;
  onBreakpoint?: () => void;
  /** Times the runs of this session took each of its exception ports (a port absent: no run has told). */
  coverage?: Record<string, number>;
}

export type KiloNode = Node<FlowNodeData, "kilo">;

function FlowNodeView({ id, data, selected }: NodeProps<KiloNode>) {
  const errs = data.diagnostics.filter((d) => d.severity === "error");
  const warns = data.diagnostics.filter((d) => d.severity !== "error");
  const cls = [
    "kilo-node",
    `fam-${data.family || "other"}`,
    selected ? "selected" : "",
    errs.length ? "has-error" : warns.length ? "has-warning" : "",
    data.state ? `state-${data.state}` : "",
    data.unknown ? "unknown" : "",
  ].join(" ");
  return (
    <div className={cls} data-testid={`node-${id}`} data-node-id={id} data-state={data.state} data-diagnostics={data.diagnostics.length}>
      {!data.entry && <Handle type="target" position={Position.Top} id="in" className="in-handle" data-testid={`in-${id}`} />}
      {data.onBreakpoint && (
        <button
          type="button"
          className={`bp-dot nodrag ${data.breakpoint ? "on" : ""}`}
          data-testid={`bp-${id}`}
          data-on={data.breakpoint ? "1" : "0"}
          aria-label={data.breakpoint ? "Remove the breakpoint" : "Set a breakpoint"}
          title={data.breakpoint ? "Breakpoint: the run pauses before this node (click, or F9, to remove it)" : "Set a breakpoint: the run pauses before this node (click, or F9 on the selected node)"}
          onClick={(e) => {
            e.stopPropagation();
            data.onBreakpoint?.();
          }}
        />
      )}
      <div className="kilo-node-head">
        <span className="kilo-node-title" title={data.label || data.title}>{data.label || data.title}</span>
        {data.state === "preplan" && <span className="badge preplan">pre-plan</span>}
        {data.state === "active" && <span className="badge active">running</span>}
        {data.state === "paused" && <span className="badge paused" data-testid={`node-paused-${id}`}>paused here</span>}
        {data.state === "failed" && <span className="badge failed">failed</span>}
        {data.state === "failed_inside" && (
          <span className="badge failed" data-testid={`node-failed-inside-${id}`} title="The routine this node invokes failed: the failing node is marked in its tab">
            failed inside
          </span>
        )}
        {data.diagnostics.length > 0 && (
          // A badge in the head, the messages in its tooltip: the card keeps its size and its ports stay put.
          <span
            className={`badge diag ${errs.length ? "error" : "warning"}`}
            data-testid={`node-diag-${id}`}
            title={data.diagnostics.map((d) => `${d.code}${d.port ? ` (${d.port})` : ""}: ${d.message}`).join("\n")}
          >
            {errs.length ? `${errs.length} ✕` : `${warns.length} !`}
          </span>
        )}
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
      <div className="kilo-ports">
        {data.ports.map((p) => {
          const bad = data.diagnostics.some((d) => d.port === p.name);
          const times = data.coverage?.[p.name];
          const cov = times === undefined ? "" : times ? "taken" : "untaken";
          const covTitle = times === undefined ? undefined : times ? `a run has taken this exception path (${times}×)` : "no run has taken this exception path yet";
          return (
            <div key={p.name} className={`kilo-port ${p.exception ? "exception" : ""} ${bad ? "bad" : ""} ${cov}`} data-testid={`port-${id}-${p.name}`} data-coverage={cov || undefined} title={covTitle}>
              <span>{p.name}</span>
              <Handle type="source" position={Position.Bottom} id={p.name} className={`out-handle ${p.exception ? "exception" : ""} ${bad ? "bad" : ""} ${cov}`} data-testid={`handle-${id}-${p.name}`} title={covTitle} />
            </div>
          );
        })}
      </div>
    </div>
  );
}

export const FlowNode = memo(FlowNodeView);
