// The open routine on the canvas: its nodes as cards, its edges, the run's marks on them.
import {
  Background,
  Controls,
  MarkerType,
  MiniMap,
  ReactFlow,
  type Connection,
  type EdgeChange,
  type NodeChange,
} from "@xyflow/react";
import { useCallback, useMemo, useState, type RefObject } from "react";
import { FlowNode, type FlowNodeData, type KiloNode } from "../FlowNode";
import type { Diagnostic } from "../generated/api";
import { edgeTypes, type KiloEdge } from "../edges";
import { nodePorts } from "../graph";
import { backEdges, edgeKey, estimatedSize, NODE_WIDTH } from "../layout";
import { withPositions, withoutNodes, withRoutine } from "../state/program";
import { nodeKey, type Coverage } from "../state/debug";
import type { RunState } from "../state/run";
import { summarize } from "../summary";
import type { EditorRoutine, NodeTypeInfo, ProgramDoc, ProgramNode } from "../types";
import { RunBanner } from "./RunBanner";

const nodeTypes = { kilo: FlowNode };

const miniColor = (n: { data?: Record<string, unknown> }) => {
  const st = n.data?.state;
  if (st === "active") return "#1f9d55";
  if (st === "paused") return "#c98a12";
  if (st === "failed") return "#c62828";
  const fam = String(n.data?.family ?? "");
  return ({ control: "#b9a6f0", variables: "#9fd8b6", services: "#f2c48a", motion: "#9dbcf2", picking: "#e8a0bd" } as Record<string, string>)[fam] ?? "#c3c8d4";
};

const isEntry = (n: ProgramNode, info: NodeTypeInfo | undefined) => n.type === "RoutineEntry" || n.type === "PlanRoutineEntry" || info?.allowed_in === "entry";

export function Canvas(props: {
  flowRef: RefObject<HTMLDivElement | null>;
  program: ProgramDoc;
  routine: EditorRoutine | undefined;
  typeInfo: Map<string, NodeTypeInfo>;
  catalogLoaded: boolean;
  selected: Set<string>;
  diagnostics: Diagnostic[];
  run: RunState;
  /** Breakpoints (`routine/node`), toggled with the dot on a card. */
  breakpoints: ReadonlySet<string>;
  onBreakpoint: (key: string) => void;
  /** The exception paths the runs of this session took: marked on the ports. */
  coverage: Coverage;
  onSelect: (ids: Set<string>) => void;
  onEdit: (update: (doc: ProgramDoc) => ProgramDoc, group?: string) => void;
  onGestureEnd: () => void;
  onDropType: (type: string, at: { x: number; y: number }) => void;
  onFocus: (routine: string | null | undefined, node: string | null | undefined) => void;
}) {
  const { program, routine, typeInfo, selected, run, onEdit, onSelect, onGestureEnd } = props;
  const [measured, setMeasured] = useState<Record<string, { width: number; height: number }>>({});

  const diagByNode = useMemo(() => {
    const m = new Map<string, Diagnostic[]>();
    for (const d of props.diagnostics) {
      if (!d.node) continue;
      const k = `${d.routine ?? ""}/${d.node}`;
      m.set(k, [...(m.get(k) ?? []), d]);
    }
    return m;
  }, [props.diagnostics]);

  const { breakpoints, onBreakpoint, coverage } = props;
  const coverageByNode = useMemo(() => {
    const m = new Map<string, Record<string, number>>();
    for (const p of coverage.ports) {
      const k = nodeKey(p.routine, p.node);
      m.set(k, { ...(m.get(k) ?? {}), [p.port]: coverage.taken[`${k}/${p.port}`] ?? 0 });
    }
    return m;
  }, [coverage]);

  const rfNodes: KiloNode[] = useMemo(() => {
    if (!routine) return [];
    return routine.nodes.map((n, i) => {
      const info = typeInfo.get(n.type);
      const key = `${routine.name}/${n.id}`;
      let state: FlowNodeData["state"] = "";
      if (run.error && run.error.routine === routine.name && run.error.node === n.id && run.status === "failed") state = "failed";
      else if (run.status === "paused" && run.paused && run.paused.routine === routine.name && run.paused.node === n.id) state = "paused";
      else if (run.active && run.active.routine === routine.name && run.active.node === n.id) state = "active";
      else if (run.preplan && run.preplan.routine === routine.name && run.preplan.node === n.id) state = "preplan";
      else if (run.visited.has(key)) state = "visited";
      const pos = n.position ?? [0, i * 120];
      return {
        id: n.id,
        type: "kilo",
        position: { x: pos[0], y: pos[1] },
        selected: selected.has(n.id),
        measured: measured[key],
        data: {
          type: n.type,
          title: info?.title ?? n.type,
          label: n.label ?? undefined,
          family: info?.family ?? "unknown",
          ports: nodePorts(n, info, program),
          entry: isEntry(n, info),
          unknown: !info && props.catalogLoaded,
          diagnostics: diagByNode.get(key) ?? [],
          state,
          summary: summarize(n.params),
          breakpoint: breakpoints.has(key),
          onBreakpoint: () => onBreakpoint(key),
          coverage: coverageByNode.get(key),
        },
      };
    });
  }, [routine, typeInfo, selected, measured, program, diagByNode, run, props.catalogLoaded, breakpoints, onBreakpoint, coverageByNode]);

  const labelOf = useCallback(
    (r: string, id: string) => {
      const n = program.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === id);
      return n?.label || (n && typeInfo.get(n.type)?.title) || id;
    },
    [program, typeInfo],
  );

  const rfEdges: KiloEdge[] = useMemo(() => {
    if (!routine) return [];
    const byId = new Map(routine.nodes.map((n) => [n.id, n]));
    const portsOf = new Map(routine.nodes.map((n) => [n.id, nodePorts(n, typeInfo.get(n.type), program)]));
    const box = (n: ProgramNode) => {
      const m = measured[`${routine.name}/${n.id}`] ?? estimatedSize(n, portsOf.get(n.id) ?? []);
      const [x, y] = n.position ?? [0, 0];
      return { x, y, w: m.width || NODE_WIDTH, h: m.height };
    };
    const back = backEdges(
      routine.nodes.map((n) => ({ id: n.id, width: 0, height: 0, ports: (portsOf.get(n.id) ?? []).map((p) => p.name), entry: isEntry(n, typeInfo.get(n.type)) })),
      routine.edges,
    );
    // The loop edges into one node share a lane, right of every card between their ends.
    const lanes = new Map<string, number>();
    const loops = routine.edges.filter((e) => back.has(edgeKey(e)) && byId.has(e.from) && byId.has(e.to));
    const spans = new Map<string, { top: number; bottom: number; right: number }>();
    for (const e of loops) {
      const a = box(byId.get(e.from)!);
      const t = box(byId.get(e.to)!);
      const sp = spans.get(e.to) ?? { top: t.y, bottom: t.y + t.h, right: t.x + t.w };
      spans.set(e.to, { top: Math.min(sp.top, a.y), bottom: Math.max(sp.bottom, a.y + a.h), right: Math.max(sp.right, a.x + a.w) });
    }
    const used: { top: number; bottom: number; x: number }[] = [];
    const laneOf = new Map<string, number>();
    for (const [to, sp] of [...spans].sort((p, q) => p[1].bottom - p[1].top - (q[1].bottom - q[1].top))) {
      let x = sp.right;
      for (const n of routine.nodes) {
        const b = box(n);
        if (b.y + b.h >= sp.top && b.y <= sp.bottom) x = Math.max(x, b.x + b.w);
      }
      x += 28;
      for (const u of [...used].sort((p, q) => p.x - q.x)) if (u.top <= sp.bottom && u.bottom >= sp.top && u.x + 16 > x) x = u.x + 16;
      used.push({ top: sp.top, bottom: sp.bottom, x });
      laneOf.set(to, x);
    }
    for (const e of loops) lanes.set(edgeKey(e), laneOf.get(e.to)!);
    return routine.edges.map((e) => {
      const ports = portsOf.get(e.from) ?? [];
      const exc = e.exception || ports.find((p) => p.name === e.port)?.exception;
      const loop = back.has(edgeKey(e));
      const cls = [exc ? "edge-exception" : "", loop ? "edge-back" : ""].join(" ").trim();
      const color = exc ? "#d33" : loop ? "#7b4de0" : "#6b7385";
      return {
        id: `${e.from}:${e.port}`,
        type: loop ? "back" : "flow",
        source: e.from,
        sourceHandle: e.port,
        target: e.to,
        targetHandle: "in",
        className: cls,
        markerEnd: { type: MarkerType.ArrowClosed, width: 16, height: 16, color },
        data: { label: ports.length > 1 ? e.port : "", laneX: lanes.get(edgeKey(e)), cls },
        animated: !!(run.active && run.active.routine === routine.name && run.active.node === e.to && run.status === "running"),
      };
    });
  }, [routine, typeInfo, program, measured, run.active, run.status]);

  const name = routine?.name ?? "";
  const onNodesChange = useCallback(
    (changes: NodeChange<KiloNode>[]) => {
      let sel: Set<string> | null = null;
      const moves: { id: string; x: number; y: number; dragging: boolean }[] = [];
      const removes: string[] = [];
      const dims: Record<string, { width: number; height: number }> = {};
      for (const c of changes) {
        if (c.type === "select") {
          sel = sel ?? new Set(selected);
          if (c.selected) sel.add(c.id);
          else sel.delete(c.id);
        } else if (c.type === "position" && c.position) {
          moves.push({ id: c.id, x: c.position.x, y: c.position.y, dragging: !!c.dragging });
        } else if (c.type === "remove") {
          removes.push(c.id);
        } else if (c.type === "dimensions" && c.dimensions) {
          dims[`${name}/${c.id}`] = c.dimensions;
        }
      }
      if (removes.length) {
        onEdit((doc) => withoutNodes(doc, name, removes));
        sel = new Set([...(sel ?? selected)].filter((x) => !removes.includes(x)));
      }
      if (sel) onSelect(sel);
      if (Object.keys(dims).length) setMeasured((m) => ({ ...m, ...dims }));
      if (moves.length) {
        // One drag is one undo step.
        onEdit((doc) => withPositions(doc, name, moves), `drag:${name}`);
        if (moves.every((m) => !m.dragging)) onGestureEnd();
      }
    },
    [selected, onEdit, onSelect, name, onGestureEnd],
  );

  const onEdgesChange = useCallback(
    (changes: EdgeChange[]) => {
      const removes = changes.filter((c) => c.type === "remove").map((c) => c.id);
      if (removes.length) onEdit((doc) => withRoutine(doc, name, (r) => (r.edges = r.edges.filter((e) => !removes.includes(`${e.from}:${e.port}`)))));
    },
    [onEdit, name],
  );

  const onConnect = useCallback(
    (c: Connection) => {
      if (!c.source || !c.target || !c.sourceHandle) return;
      onEdit((doc) =>
        withRoutine(doc, name, (r) => {
          r.edges = r.edges.filter((e) => !(e.from === c.source && e.port === c.sourceHandle));
          r.edges.push({ from: c.source, port: c.sourceHandle as string, to: c.target });
        }),
      );
    },
    [onEdit, name],
  );

  return (
    <div
      className="flow"
      ref={props.flowRef}
      data-testid="canvas"
      onDrop={(ev) => {
        ev.preventDefault();
        const type = ev.dataTransfer.getData("application/kilobot-node") || ev.dataTransfer.getData("text/plain");
        if (type && typeInfo.has(type)) props.onDropType(type, { x: ev.clientX, y: ev.clientY });
      }}
      onDragOver={(e) => {
        e.preventDefault();
        e.dataTransfer.dropEffect = "copy";
      }}
    >
      <RunBanner run={run} labelOf={labelOf} onFocus={props.onFocus} />
      <ReactFlow
        nodes={rfNodes}
        edges={rfEdges}
        nodeTypes={nodeTypes}
        onNodesChange={onNodesChange}
        onEdgesChange={onEdgesChange}
        onConnect={onConnect}
        onNodeDragStop={props.onGestureEnd}
        isValidConnection={(c) => c.targetHandle === "in" || c.targetHandle === null}
        deleteKeyCode={["Delete", "Backspace"]}
        multiSelectionKeyCode={["Shift", "Control", "Meta"]}
        edgeTypes={edgeTypes}
        minZoom={0.2}
        maxZoom={2}
        defaultEdgeOptions={{ interactionWidth: 14 }}
        proOptions={{ hideAttribution: true }}
      >
        <MiniMap pannable zoomable nodeStrokeWidth={3} nodeColor={miniColor} style={{ width: 150, height: 110 }} />
        <Controls />
        <Background gap={20} />
      </ReactFlow>
    </div>
  );
}
