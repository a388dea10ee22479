// How connections look: forward edges as rounded steps, loop edges routed up the right-hand side
// of the flow, both labelled with their port when the source node has several.
import { BaseEdge, EdgeLabelRenderer, getSmoothStepPath, type Edge, type EdgeProps } from "@xyflow/react";
import { memo } from "react";

export interface KiloEdgeData extends Record<string, unknown> {
  /** Port name shown on the edge ("" for none). */
  label: string;
  /** For a loop edge: x of the lane it runs up in (flow coordinates). */
  laneX?: number;
  /** CSS class of the label: "edge-exception", "edge-back" or "". */
  cls?: string;
}

export type KiloEdge = Edge<KiloEdgeData, "flow" | "back">;

function Label(props: { x: number; y: number; text: string; cls: string }) {
  if (!props.text) return null;
  return (
    <EdgeLabelRenderer>
      <div className={`edge-label ${props.cls}`} style={{ transform: `translate(0, -50%) translate(${props.x + 6}px, ${props.y}px)` }}>
        {props.text}
      </div>
    </EdgeLabelRenderer>
  );
}

function FlowEdgeView(p: EdgeProps<KiloEdge>) {
  const [path] = getSmoothStepPath({ ...p, borderRadius: 10, offset: 16 });
  // The label sits just below the port, where it is clear which port the edge leaves.
  return (
    <>
      <BaseEdge id={p.id} path={path} markerEnd={p.markerEnd} style={p.style} interactionWidth={14} />
      <Label x={p.sourceX} y={p.sourceY + 16} text={p.data?.label ?? ""} cls={p.data?.cls ?? ""} />
    </>
  );
}

function BackEdgeView(p: EdgeProps<KiloEdge>) {
  const r = 10;
  const drop = 16;
  const lane = Math.max(p.data?.laneX ?? p.sourceX + 140, p.sourceX + 2 * r, p.targetX + 2 * r);
  const y0 = p.sourceY + drop;
  const y1 = p.targetY - drop;
  // Down from the port, right to the lane, up the lane, left above the target, down into it.
  const path = [
    `M ${p.sourceX} ${p.sourceY}`,
    `L ${p.sourceX} ${y0 - r}`,
    `Q ${p.sourceX} ${y0} ${p.sourceX + r} ${y0}`,
    `L ${lane - r} ${y0}`,
    `Q ${lane} ${y0} ${lane} ${y0 - r}`,
    `L ${lane} ${y1 + r}`,
    `Q ${lane} ${y1} ${lane - r} ${y1}`,
    `L ${p.targetX + r} ${y1}`,
    `Q ${p.targetX} ${y1} ${p.targetX} ${y1 + r}`,
    `L ${p.targetX} ${p.targetY}`,
  ].join(" ");
  return (
    <>
      <BaseEdge id={p.id} path={path} markerEnd={p.markerEnd} style={p.style} interactionWidth={14} />
      <Label x={p.sourceX} y={p.sourceY + 16} text={p.data?.label ?? ""} cls={p.data?.cls ?? ""} />
    </>
  );
}

export const edgeTypes = { flow: memo(FlowEdgeView), back: memo(BackEdgeView) };
