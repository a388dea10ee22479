// The open routine on the canvas: its nodes as cards, its edges, the run's marks on them.
// The wheel scrolls the canvas (Shift+wheel sideways); Ctrl+wheel and a pinch zoom. The minimap
// is small, can be hidden, and starts hidden on a small canvas.
import {
  Background,
  ControlButton,
  Controls,
  MarkerType,
  MiniMap,
  ReactFlow,
  useReactFlow,
  type Connection,
  type EdgeChange,
  type NodeChange,
} from "@xyflow/react";
import { useCallback, useEffect, useMemo, useRef, useState, type RefObject } from "react";
import { FlowNode, type FlowNodeData, type KiloNode } from "../FlowNode";
import type { Diagnostic } from "../generated/api";
import { edgeTypes, type KiloEdge } from "../edges";
import { nodePorts } from "../graph";
import { backEdges, edgeKey, estimatedSize, NODE_WIDTH } from "../layout";
import { isLoose, mainPort, withPositions, withSplice, withWire, withoutNodes, withRoutine } from "../state/program";
import { nodeKey, type Coverage } from "../state/debug";
import { failureMark, type RunState } from "../state/run";
import { summarize } from "../summary";
import type { EditorRoutine, NodeTypeInfo, ProgramDoc, ProgramNode } from "../types";
import { addGroup, addNote, GROUP_PREFIX, GroupView, groupBox, isDecor, NOTE_PREFIX, NOTE_SIZE, NoteView, removeDecor, type GroupNode, type NoteNode } from "./CanvasDecor";
import { allowedIn } from "./Palette";
import { QuickAdd, type QuickAddAt } from "./QuickAdd";
import { RunBanner } from "./RunBanner";
import { SaveSnippet } from "./SaveSnippet";

const nodeTypes = { kilo: FlowNode, note: NoteView, group: GroupView };
type CanvasNode = KiloNode | NoteNode | GroupNode;

const miniColor = (n: { data?: Record<string, unknown> }) => {
  const st = n.data?.state;
  if (st === "active") return "#1f9d55";
  if (st === "paused") return "#c98a12";
  if (st === "failed" || st === "failed_inside") return "#c62828";
  const fam = String(n.data?.family ?? "");
  return ({ control: "#b9a6f0", variables: "#9fd8b6", services: "#f2c48a", motion: "#9dbcf2", picking: "#e8a0bd" } as Record<string, string>)[fam] ?? "#c3c8d4";
};

/** A canvas smaller than this (px) starts without the minimap: it would hide too much of it. */
const MINIMAP_MIN_CANVAS = { width: 760, height: 440 };
const MINIMAP_KEY = "kilobot.minimap";

/** Whether the minimap is shown: as last chosen in this browser, else by the canvas' size. */
function useMinimap(flowRef: RefObject<HTMLDivElement | null>) {
  const [chosen, setChosen] = useState<boolean | null>(() => {
    const v = window.localStorage.getItem(MINIMAP_KEY);
    return v === "1" ? true : v === "0" ? false : null;
  });
  const [big, setBig] = useState(true);
  useEffect(() => {
    const el = flowRef.current;
    if (!el) return;
    const measure = () => setBig(el.clientWidth >= MINIMAP_MIN_CANVAS.width && el.clientHeight >= MINIMAP_MIN_CANVAS.height);
    measure();
    const ro = new ResizeObserver(measure);
    ro.observe(el);
    return () => ro.disconnect();
  }, [flowRef]);
  const shown = chosen ?? big;
  const toggle = useCallback(() => {
    const next = !shown;
    window.localStorage.setItem(MINIMAP_KEY, next ? "1" : "0");
    setChosen(next);
  }, [shown]);
  return { shown, toggle };
}

/** Where a mouse or touch event happened (a touch's first changed point). */
const pointOf = (ev: MouseEvent | TouchEvent | React.MouseEvent): { clientX: number; clientY: number; target: EventTarget | null } =>
  "changedTouches" in ev ? ev.changedTouches[0] : ev;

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
  /** The program has been edited since the shown run started: its failure mark is not drawn. */
  runOfEarlierVersion?: boolean;
  /** Breakpoints (`routine/node`), toggled with the dot on a card. */
  breakpoints: ReadonlySet<string>;
  onBreakpoint: (key: string) => void;
  /** The exception paths the runs of this session took: marked on the ports. */
  coverage: Coverage;
  onSelect: (ids: Set<string>) => void;
  onEdit: (update: (doc: ProgramDoc) => ProgramDoc, group?: string) => void;
  onGestureEnd: () => void;
  /** Add a node of `type` at screen point `at`, wired from `from` when given. */
  onDropType: (type: string, at: { x: number; y: number }, from?: { node: string; port: string }) => void;
  onFocus: (routine: string | null | undefined, node: string | null | undefined) => void;
  /** Insert the snippet `name` at screen point `at`. */
  onDropSnippet?: (name: string, at: { x: number; y: number }) => void;
  /** Save the selected nodes as snippet `name`. */
  onSaveSnippet?: (name: string, description: string) => Promise<void>;
}) {
  const { program, routine, typeInfo, selected, run, onEdit, onSelect, onGestureEnd } = props;
  const [measured, setMeasured] = useState<Record<string, { width: number; height: number }>>({});
  const minimap = useMinimap(props.flowRef);
  const earlier = !!props.runOfEarlierVersion;
  const [quick, setQuick] = useState<QuickAddAt | null>(null);
  const [savingSnippet, setSavingSnippet] = useState(false);
  /** The wire a dragged loose node would be spliced onto (its edge id). */
  const [spliceOnto, setSpliceOnto] = useState<string | null>(null);
  const pointer = useRef({ x: 0, y: 0 });
  /** Selected notes and groups (RF ids): the program's selection holds nodes only. */
  const [decorSelected, setDecorSelected] = useState<Set<string>>(new Set());
  const rf = useReactFlow();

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
      const failed = failureMark(run, routine.name, n.id);
      if (failed) state = earlier ? "" : failed;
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
  }, [routine, typeInfo, selected, measured, program, diagByNode, run, earlier, props.catalogLoaded, breakpoints, onBreakpoint, coverageByNode]);

  const boxOf = useCallback(
    (id: string) => {
      const n = routine?.nodes.find((x) => x.id === id);
      if (!n || !routine) return null;
      const m = measured[`${routine.name}/${n.id}`] ?? estimatedSize(n, nodePorts(n, typeInfo.get(n.type), program));
      const [x, y] = n.position ?? [0, 0];
      return { x, y, w: m.width || NODE_WIDTH, h: m.height };
    },
    [routine, measured, typeInfo, program],
  );

  const name = routine?.name ?? "";
  const decorNodes: (NoteNode | GroupNode)[] = useMemo(() => {
    if (!routine) return [];
    const out: (NoteNode | GroupNode)[] = [];
    for (const g of routine.groups ?? []) {
      const b = groupBox(g, boxOf);
      if (!b) continue;
      const id = GROUP_PREFIX + g.id;
      out.push({
        id, type: "group", position: { x: b.x, y: b.y }, width: b.w, height: b.h, zIndex: -1,
        selected: decorSelected.has(id), dragHandle: ".canvas-group-head",
        data: { label: g.label ?? "", count: g.nodes?.length ?? 0, onLabel: (label) => onEdit((d) => withRoutine(d, name, (r) => void (r.groups = (r.groups ?? []).map((x) => (x.id === g.id ? { ...x, label } : x))))) },
      });
    }
    for (const n of routine.notes ?? []) {
      const id = NOTE_PREFIX + n.id;
      const [w, h] = n.size ?? NOTE_SIZE;
      out.push({
        id, type: "note", position: { x: n.position?.[0] ?? 0, y: n.position?.[1] ?? 0 }, width: w, height: h,
        selected: decorSelected.has(id),
        data: {
          text: n.text ?? "",
          onText: (text) => onEdit((d) => withRoutine(d, name, (r) => void (r.notes = (r.notes ?? []).map((x) => (x.id === n.id ? { ...x, text } : x))))),
          onResize: (x, y, ww, hh) => onEdit((d) => withRoutine(d, name, (r) => void (r.notes = (r.notes ?? []).map((q) => (q.id === n.id ? { ...q, position: [Math.round(x), Math.round(y)], size: [Math.round(ww), Math.round(hh)] } : q))))),
        },
      });
    }
    return out;
  }, [routine, boxOf, decorSelected, onEdit, name]);
  const allNodes: CanvasNode[] = useMemo(() => [...decorNodes, ...rfNodes], [decorNodes, rfNodes]);

  /** Changes to notes and groups (moves, selection, removal); the rest is left for the program's nodes. */
  const decorChanges = useCallback(
    (changes: NodeChange<CanvasNode>[]): NodeChange<KiloNode>[] => {
      const rest: NodeChange<KiloNode>[] = [];
      let sel: Set<string> | null = null;
      const removes: string[] = [];
      for (const c of changes) {
        const id = "id" in c ? c.id : "";
        if (!isDecor(id)) {
          rest.push(c as NodeChange<KiloNode>);
          continue;
        }
        if (c.type === "select") {
          sel = sel ?? new Set(decorSelected);
          if (c.selected) sel.add(id);
          else sel.delete(id);
        } else if (c.type === "remove") removes.push(id);
        else if (c.type === "position" && c.position) {
          const p = c.position;
          if (id.startsWith(NOTE_PREFIX)) {
            const nid = id.slice(NOTE_PREFIX.length);
            onEdit((d) => withRoutine(d, name, (r) => void (r.notes = (r.notes ?? []).map((x) => (x.id === nid ? { ...x, position: [Math.round(p.x), Math.round(p.y)] } : x)))), `drag:${name}`);
          } else {
            // a group moves its nodes by as much as its frame moved
            const g = routine?.groups?.find((x) => GROUP_PREFIX + x.id === id);
            const b = g && groupBox(g, boxOf);
            if (g && b) {
              const dx = p.x - b.x;
              const dy = p.y - b.y;
              const members = g.nodes ?? [];
              const moves = members.map((m) => boxOf(m)).map((bb, i) => (bb ? { id: members[i], x: bb.x + dx, y: bb.y + dy } : null)).filter((m) => m !== null);
              if (dx || dy) onEdit((d) => withPositions(d, name, moves), `drag:${name}`);
            }
          }
          if (!c.dragging) onGestureEnd();
        }
      }
      if (sel) setDecorSelected(sel);
      if (removes.length) {
        onEdit((d) => withRoutine(d, name, (r) => removeDecor(r, removes)));
        setDecorSelected((s0) => new Set([...s0].filter((x) => !removes.includes(x))));
      }
      return rest;
    },
    [decorSelected, onEdit, name, routine, boxOf, onGestureEnd],
  );

  /** A note in the middle of the canvas' view. */
  const newNote = useCallback(() => {
    const el = props.flowRef.current;
    if (!el) return;
    const b = el.getBoundingClientRect();
    const at = rf.screenToFlowPosition({ x: b.left + b.width / 2 - NOTE_SIZE[0] / 2, y: b.top + b.height / 2 - NOTE_SIZE[1] / 2 });
    onEdit((d) => withRoutine(d, name, (r) => void addNote(r, at.x, at.y)));
  }, [props.flowRef, rf, onEdit, name]);

  /** A group around the selected nodes. */
  const newGroup = useCallback(() => {
    if (!selected.size) return;
    onEdit((d) => withRoutine(d, name, (r) => void addGroup(r, [...selected].filter((id) => r.nodes.some((n) => n.id === id)))));
  }, [selected, onEdit, name]);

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
      const id = `${e.from}:${e.port}`;
      const cls = [exc ? "edge-exception" : "", loop ? "edge-back" : "", id === spliceOnto ? "edge-splice" : ""].join(" ").trim();
      const color = exc ? "#d33" : loop ? "#7b4de0" : "#6b7385";
      return {
        id,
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
  }, [routine, typeInfo, program, measured, run.active, run.status, spliceOnto]);

  const onNodesChange = useCallback(
    (all: NodeChange<CanvasNode>[]) => {
      const changes = decorChanges(all);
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
    [selected, onEdit, onSelect, name, onGestureEnd, decorChanges],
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
      onEdit((doc) => withWire(doc, name, c.source, c.sourceHandle as string, c.target));
    },
    [onEdit, name],
  );

  /** The wire under screen point (x, y) that a dragged loose node `id` may be spliced onto. */
  const wireUnder = useCallback(
    (id: string, x: number, y: number): string | null => {
      if (!routine || !isLoose(routine, id)) return null;
      const node = routine.nodes.find((n) => n.id === id);
      if (!node || !mainPort(nodePorts(node, typeInfo.get(node.type), program))) return null;
      for (const el of document.elementsFromPoint(x, y)) {
        const edge = el.closest(".react-flow__edge");
        const eid = edge?.getAttribute("data-id");
        if (eid && rfEdges.some((e) => e.id === eid && e.source !== id && e.target !== id)) return eid;
      }
      return null;
    },
    [routine, typeInfo, program, rfEdges],
  );

  const splice = useCallback(
    (id: string, edgeId: string) => {
      const edge = rfEdges.find((e) => e.id === edgeId);
      const node = routine?.nodes.find((n) => n.id === id);
      const out = node && mainPort(nodePorts(node, typeInfo.get(node.type), program));
      if (!edge || !edge.sourceHandle || !out) return;
      onEdit((doc) => withSplice(doc, name, id, { from: edge.source, port: edge.sourceHandle! }, out));
      onGestureEnd();
    },
    [rfEdges, routine, typeInfo, program, onEdit, onGestureEnd, name],
  );

  /** The node types the open routine allows, for quick-add. */
  const addable = useMemo(
    () => [...typeInfo.values()].filter((t) => t.allowed_in !== "entry" && allowedIn(t, routine?.kind ?? "routine")),
    [typeInfo, routine?.kind],
  );

  return (
    <div
      className="flow"
      ref={props.flowRef}
      data-testid="canvas"
      tabIndex={-1}
      onMouseMove={(e) => (pointer.current = { x: e.clientX, y: e.clientY })}
      onKeyDown={(e) => {
        // "/" on the canvas opens quick-add where the pointer is (letters are shortcuts: F, L)
        const t = e.target as HTMLElement;
        if (e.key !== "/" || e.ctrlKey || e.metaKey || t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.tagName === "SELECT") return;
        e.preventDefault();
        setQuick({ ...pointer.current, text: "" });
      }}
      onDoubleClick={(e) => {
        if ((e.target as HTMLElement).classList.contains("react-flow__pane")) setQuick({ x: e.clientX, y: e.clientY, text: "" });
      }}
      onDrop={(ev) => {
        ev.preventDefault();
        const snippet = ev.dataTransfer.getData("application/kilobot-snippet");
        if (snippet) {
          props.onDropSnippet?.(snippet, { x: ev.clientX, y: ev.clientY });
          return;
        }
        const type = ev.dataTransfer.getData("application/kilobot-node") || ev.dataTransfer.getData("text/plain");
        if (type && typeInfo.has(type)) props.onDropType(type, { x: ev.clientX, y: ev.clientY });
      }}
      onDragOver={(e) => {
        e.preventDefault();
        e.dataTransfer.dropEffect = "copy";
      }}
    >
      <RunBanner run={run} labelOf={labelOf} onFocus={props.onFocus} earlierVersion={earlier} />
      <ReactFlow<CanvasNode, KiloEdge>
        nodes={allNodes}
        edges={rfEdges}
        nodeTypes={nodeTypes}
        onNodesChange={onNodesChange}
        onEdgesChange={onEdgesChange}
        onConnect={onConnect}
        onNodeDrag={(ev, node) => {
          const p = pointOf(ev);
          const w = wireUnder(node.id, p.clientX, p.clientY);
          if (w !== spliceOnto) setSpliceOnto(w);
        }}
        onNodeDragStop={(ev, node) => {
          props.onGestureEnd();
          const p = pointOf(ev);
          const w = wireUnder(node.id, p.clientX, p.clientY);
          setSpliceOnto(null);
          if (w) splice(node.id, w);
        }}
        onConnectEnd={(ev, state) => {
          // a wire dropped on the empty canvas: add the node it should go to
          if (state.isValid || state.toNode || !state.fromNode || !state.fromHandle?.id || state.fromHandle.type !== "source") return;
          const p = pointOf(ev);
          if (document.elementsFromPoint(p.clientX, p.clientY).some((el) => el.closest(".react-flow__node, .react-flow__controls, .react-flow__minimap"))) return;
          setQuick({ x: p.clientX, y: p.clientY, text: "", from: { node: state.fromNode.id, port: state.fromHandle.id } });
        }}
        zoomOnDoubleClick={false}
        isValidConnection={(c) => c.targetHandle === "in" || c.targetHandle === null}
        deleteKeyCode={["Delete", "Backspace"]}
        multiSelectionKeyCode={["Shift", "Control", "Meta"]}
        edgeTypes={edgeTypes}
        minZoom={0.2}
        maxZoom={2}
        panOnScroll
        panOnScrollSpeed={0.8}
        zoomOnScroll={false}
        zoomOnPinch
        zoomActivationKeyCode={["Control", "Meta"]}
        defaultEdgeOptions={{ interactionWidth: 14 }}
        proOptions={{ hideAttribution: true }}
      >
        {minimap.shown && <MiniMap pannable zoomable nodeStrokeWidth={3} nodeColor={miniColor} style={{ width: 120, height: 80 }} />}
        <Controls>
          <ControlButton
            onClick={minimap.toggle}
            className={`minimap-toggle ${minimap.shown ? "on" : ""}`}
            data-testid="minimap-toggle"
            data-on={minimap.shown ? "1" : "0"}
            title={minimap.shown ? "Hide the minimap" : "Show the minimap"}
            aria-label={minimap.shown ? "Hide the minimap" : "Show the minimap"}
          >
            map
          </ControlButton>
          <ControlButton onClick={newNote} data-testid="add-note" title="Add a note to this routine's canvas" aria-label="Add a note">
            note
          </ControlButton>
          <ControlButton
            onClick={newGroup}
            disabled={selected.size === 0}
            data-testid="add-group"
            title={selected.size ? `Frame the ${selected.size} selected node(s) as a group` : "Select nodes to group them"}
            aria-label="Group the selected nodes"
          >
            group
          </ControlButton>
          {props.onSaveSnippet && (
            <ControlButton
              onClick={() => setSavingSnippet(true)}
              disabled={selected.size === 0}
              data-testid="save-snippet-open"
              title={selected.size ? `Save the ${selected.size} selected node(s) as a snippet (the palette's Snippets)` : "Select nodes to save them as a snippet"}
              aria-label="Save the selected nodes as a snippet"
            >
              snip
            </ControlButton>
          )}
        </Controls>
        <Background gap={20} />
      </ReactFlow>
      {savingSnippet && props.onSaveSnippet && <SaveSnippet count={selected.size} onSave={props.onSaveSnippet} onClose={() => setSavingSnippet(false)} />}
      {quick && (
        <QuickAdd
          at={quick}
          types={addable}
          onClose={() => setQuick(null)}
          onPick={(type) => {
            setQuick(null);
            props.onDropType(type, { x: quick.x, y: quick.y }, quick.from);
          }}
        />
      )}
    </div>
  );
}
