// The KiloBot IDE: palette, routine tabs, canvas, parameters, 3D view, run controls and panels.
import {
  Background,
  Controls,
  MarkerType,
  MiniMap,
  ReactFlow,
  type Connection,
  type EdgeChange,
  type NodeChange,
  useReactFlow,
} from "@xyflow/react";
import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import { api, ApiError, wsUrl } from "./api";
import { FlowNode, type FlowNodeData, type KiloNode } from "./FlowNode";
import { assertNever, type CellInfo, type Diagnostic, type ProgramInfo, type RunEvent, type RunResult, type SceneInfo, type ServerMessage } from "./generated/api";
import { edgeTypes, type KiloEdge } from "./edges";
import { freshId, nodePorts } from "./graph";
import { backEdges, edgeKey, estimatedSize, layoutRoutine, needsLayout, NODE_WIDTH } from "./layout";
import { summarize } from "./summary";
import { ParamForm, targetParams } from "./ParamForm";
import { Timeline, type PlanRow } from "./Timeline";
import { emptyProgram, type Catalog, type Json, type NodeTypeInfo, type ProgramDoc, type ProgramEdge, type ProgramNode, type Routine } from "./types";
import { SafeStatePanel } from "./SafeStatePanel";

const nodeTypes = { kilo: FlowNode };
const clone = <T,>(x: T): T => JSON.parse(JSON.stringify(x)) as T;
/** Below this zoom card text is hard to read: the view scrolls instead of shrinking further. */
const MIN_FIT_ZOOM = 0.75;
const LAYOUT_KEY = "kilobot.ide.layout";

interface PanelSizes { side: number; bottom: number; viewer: number }
const DEFAULT_SIZES: PanelSizes = { side: 440, bottom: 190, viewer: 0.58 };
function loadSizes(): PanelSizes {
  try {
    const s = JSON.parse(localStorage.getItem(LAYOUT_KEY) ?? "{}") as Partial<PanelSizes>;
    return { ...DEFAULT_SIZES, ...s };
  } catch {
    return DEFAULT_SIZES;
  }
}

/** A program with every routine that lacks node positions laid out automatically. */
async function withLayout(doc: ProgramDoc, types: Map<string, NodeTypeInfo>): Promise<ProgramDoc> {
  const next = clone(doc);
  for (const r of next.routines) {
    if (!needsLayout(r.nodes)) continue;
    const pos = await layoutRoutine(next, r, types);
    for (const n of r.nodes) n.position = pos.get(n.id);
  }
  return next;
}

/** A drag bar that resizes a panel; `onMove` gets the pointer offset since the press. */
function Splitter(props: { dir: "col" | "row"; onStart: () => void; onMove: (d: number) => void; testid: string }) {
  return (
    <div
      className={`splitter splitter-${props.dir}`}
      data-testid={props.testid}
      onPointerDown={(e) => {
        e.preventDefault();
        const el = e.currentTarget;
        el.setPointerCapture(e.pointerId);
        const x0 = e.clientX;
        const y0 = e.clientY;
        props.onStart();
        const move = (m: PointerEvent) => props.onMove(props.dir === "col" ? m.clientX - x0 : m.clientY - y0);
        const up = () => {
          el.removeEventListener("pointermove", move);
          el.removeEventListener("pointerup", up);
        };
        el.addEventListener("pointermove", move);
        el.addEventListener("pointerup", up);
      }}
    />
  );
}

type RunStatus = "idle" | "starting" | "running" | "paused" | "finished" | "failed" | "stopped";
interface LogLine { t: number; level: string; text: string; routine?: string | null; node?: string | null }
interface RunState {
  id: string | null;
  status: RunStatus;
  active: { routine: string; node: string } | null;
  preplan: { routine: string; node: string; state: string; reason: string } | null;
  robot: { node: string; fraction: number } | null;
  visited: Set<string>;
  trace: string[];
  variables: Record<string, unknown>;
  log: LogLine[];
  plans: PlanRow[];
  t: number;
  error: { code?: string; routine?: string | null; node?: string | null; message?: string } | null;
  result: RunResult | null;
}
const idleRun = (): RunState => ({ id: null, status: "idle", active: null, preplan: null, robot: null, visited: new Set(), trace: [], variables: {}, log: [], plans: [], t: 0, error: null, result: null });

function planRow(rows: PlanRow[], routine: string, invocation: number): [PlanRow[], PlanRow] {
  const key = `${routine}#${invocation}`;
  const next = [...rows];
  let i = next.findIndex((r) => r.key === key);
  if (i < 0) {
    next.push({ key, routine, invocation });
    i = next.length - 1;
  }
  const row = { ...next[i] };
  next[i] = row;
  return [next, row];
}

/** Hit/miss and waiting of each invocation from the run result (docs/language.md §8 `plans`). */
function mergePlans(rows: PlanRow[], result: RunResult | null | undefined): PlanRow[] {
  let out = rows;
  for (const p of result?.plans ?? []) {
    const [next, r] = planRow(out, p.routine, p.invocation);
    if (p.hit !== undefined) r.hit = p.hit;
    if (p.preplanned !== undefined) r.preplanned = p.preplanned;
    if (p.result && !r.result) r.result = p.result;
    out = next;
  }
  return out;
}

/** The run state after one message of the run's event stream. */
function reduceRun(s: RunState, ev: RunEvent | ServerMessage): RunState {
  const n: RunState = { ...s, t: "t" in ev && typeof ev.t === "number" ? ev.t : s.t };
  switch (ev.type) {
    case "node_entered":
      n.active = { routine: ev.routine, node: ev.node };
      n.trace = [...s.trace, `${ev.routine}/${ev.node}`];
      break;
    case "node_left":
      n.visited = new Set(s.visited);
      n.visited.add(`${ev.routine}/${ev.node}`);
      break;
    case "variable_changed":
      n.variables = { ...s.variables, [ev.name]: ev.value };
      break;
    case "log":
      n.log = [...s.log, { t: ev.t, level: ev.level, text: ev.message, routine: ev.routine, node: ev.node }].slice(-500);
      break;
    case "preplan_position":
      n.preplan = ev.node && ev.routine ? { routine: ev.routine, node: ev.node, state: ev.state, reason: ev.reason } : null;
      break;
    case "planning_started": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.planStart = ev.t;
      r.preplanned = ev.preplanned;
      n.plans = rows;
      break;
    }
    case "planning_finished": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.planEnd = ev.t;
      if (r.planStart === undefined) r.planStart = ev.t - ev.planning_s;
      r.preplanned = ev.preplanned;
      r.result = ev.ok ? "ok" : "failed";
      r.failure = ev.failure ? String((ev.failure as Record<string, unknown>).message ?? "") : undefined;
      n.plans = rows;
      if (!ev.ok && ev.failure) {
        const f = ev.failure as Record<string, unknown>;
        n.log = [...s.log, { t: ev.t, level: "warning", text: `no plan for ${ev.routine} #${ev.invocation}: ${String(f.message ?? "")}`, routine: (f.routine as string) ?? ev.routine, node: (f.node as string) ?? ev.node }].slice(-500);
      }
      break;
    }
    case "waiting_started": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.waitStart = ev.t;
      n.plans = rows;
      break;
    }
    case "waiting_finished": {
      const [rows, r] = planRow(s.plans, ev.routine, ev.invocation);
      r.waitEnd = ev.t;
      if (r.waitStart === undefined) r.waitStart = ev.t - ev.waiting_s;
      r.hit = ev.hit;
      n.plans = rows;
      break;
    }
    case "robot_progress":
      n.robot = { node: ev.node, fraction: ev.fraction };
      break;
    case "run_ended":
      n.status = ev.status;
      n.error = (ev.error as RunState["error"]) ?? null;
      n.active = ev.status === "failed" && n.error?.node ? { routine: String(n.error.routine), node: String(n.error.node) } : null;
      n.preplan = null;
      n.robot = null;
      break;
    case "stream_end":
      if (s.status === "running" || s.status === "paused" || s.status === "starting") n.status = ev.status as RunStatus;
      break;
    case "hello":
    case "param_edited":
    case "scene_status":
      break;
    default:
      assertNever(ev);
  }
  return n;
}

export default function App() {
  const rf = useReactFlow();
  const [catalog, setCatalog] = useState<Catalog | null>(null);
  const [catalogError, setCatalogError] = useState<string | null>(null);
  const [program, setProgram] = useState<ProgramDoc>(() => emptyProgram("untitled", "ur5_bin"));
  const [storedName, setStoredName] = useState<string | null>(null);
  const [revision, setRevision] = useState(0);
  const [dirty, setDirty] = useState(false);
  const [nameInput, setNameInput] = useState("untitled");
  const [activeRoutine, setActiveRoutine] = useState("main");
  const [selected, setSelected] = useState<Set<string>>(new Set());
  const [measured, setMeasured] = useState<Record<string, { width: number; height: number }>>({});
  const [diagnostics, setDiagnostics] = useState<Diagnostic[]>([]);
  const [compileState, setCompileState] = useState<"idle" | "compiling" | "ok" | "errors" | "unavailable">("idle");
  const [programs, setPrograms] = useState<ProgramInfo[]>([]);
  const [cells, setCells] = useState<CellInfo[]>([]);
  const [scenes, setScenes] = useState<SceneInfo[]>([]);
  const [scenesLoaded, setScenesLoaded] = useState(false);
  const [scene, setScene] = useState<string>("");
  const [preplan, setPreplan] = useState(true);
  const [timeScale, setTimeScale] = useState(1);
  const [follow, setFollow] = useState(true);
  const [run, setRun] = useState<RunState>(idleRun);
  const [bottomTab, setBottomTab] = useState<"problems" | "log" | "variables" | "timeline" | "trace">("problems");
  const [message, setMessage] = useState<{ kind: "info" | "error"; text: string } | null>(null);
  const [conflict, setConflict] = useState<number | null>(null);
  const [search, setSearch] = useState("");
  const [newRoutine, setNewRoutine] = useState("");
  const [show3d, setShow3d] = useState(() => new URLSearchParams(window.location.search).get("view3d") !== "0");
  const [sceneConnected, setSceneConnected] = useState(false);
  const [big3d, setBig3d] = useState(false);
  const [sizes, setSizes] = useState<PanelSizes>(loadSizes);
  const sizesAtPress = useRef(sizes);
  const sideRef = useRef<HTMLElement | null>(null);
  const flowRef = useRef<HTMLDivElement | null>(null);
  useEffect(() => {
    localStorage.setItem(LAYOUT_KEY, JSON.stringify(sizes));
  }, [sizes]);
  const past = useRef<ProgramDoc[]>([]);
  const future = useRef<ProgramDoc[]>([]);
  const dragSnapshot = useRef<ProgramDoc | null>(null);
  const clipboard = useRef<{ nodes: ProgramNode[]; edges: ProgramEdge[] } | null>(null);
  const programRef = useRef(program);
  programRef.current = program;
  const wsRef = useRef<WebSocket | null>(null);

  const typeInfo = useMemo(() => new Map((catalog?.node_types ?? []).map((t) => [t.type, t])), [catalog]);
  const typeInfoRef = useRef(typeInfo);
  typeInfoRef.current = typeInfo;

  /**
   * Show the whole routine when it fits at a readable zoom; otherwise show its top (the entry) at
   * the smallest readable zoom, and the rest of the flow is reached by scrolling.
   */
  const showRoutine = useCallback(() => {
    const nodes = rf.getNodes();
    const el = flowRef.current;
    if (!nodes.length || !el) return;
    const b = rf.getNodesBounds(nodes);
    const w = el.clientWidth;
    const h = el.clientHeight;
    const pad = 40;
    const fit = Math.min(1, (w - 2 * pad) / Math.max(b.width, 1), (h - 2 * pad) / Math.max(b.height, 1));
    if (fit >= MIN_FIT_ZOOM) {
      void rf.fitView({ padding: 0.08, maxZoom: 1, duration: 0 });
      return;
    }
    const z = MIN_FIT_ZOOM;
    // Too wide: centre on the entry, where a reader starts.
    const entry = nodes.find((n) => (n.data as FlowNodeData).entry);
    const ex = entry ? entry.position.x + (entry.measured?.width ?? NODE_WIDTH) / 2 : b.x + b.width / 2;
    const x = b.width * z <= w - 2 * pad ? (w - b.width * z) / 2 - b.x * z : Math.min(pad - b.x * z, Math.max(w - pad - (b.x + b.width) * z, w / 2 - ex * z));
    const y = b.height * z <= h - 2 * pad ? (h - b.height * z) / 2 - b.y * z : pad + 16 - b.y * z;
    void rf.setViewport({ x, y, zoom: z });
  }, [rf]);
  const showSoon = useCallback(() => {
    // Twice: once the cards are drawn, and again once they have been measured.
    setTimeout(showRoutine, 40);
    setTimeout(showRoutine, 160);
  }, [showRoutine]);
  const routine: Routine | undefined = program.routines.find((r) => r.name === activeRoutine) ?? program.routines[0];

  // ------------------------------------------------------------------ program edits (undoable)
  const commit = useCallback((next: ProgramDoc) => {
    past.current.push(programRef.current);
    if (past.current.length > 200) past.current.shift();
    future.current = [];
    setProgram(next);
    setDirty(true);
  }, []);

  const editRoutine = useCallback(
    (fn: (r: Routine) => void, live = false) => {
      const next = clone(programRef.current);
      const r = next.routines.find((x) => x.name === activeRoutine);
      if (!r) return;
      fn(r);
      if (live) {
        setProgram(next);
        setDirty(true);
      } else commit(next);
    },
    [activeRoutine, commit],
  );

  const undo = useCallback(() => {
    const prev = past.current.pop();
    if (!prev) return;
    future.current.push(programRef.current);
    setProgram(prev);
    setDirty(true);
  }, []);
  const redo = useCallback(() => {
    const next = future.current.pop();
    if (!next) return;
    past.current.push(programRef.current);
    setProgram(next);
    setDirty(true);
  }, []);

  const loadDocument = useCallback((doc: ProgramDoc, name: string | null, rev: number) => {
    past.current = [];
    future.current = [];
    setProgram(doc);
    setStoredName(name);
    setRevision(rev);
    setDirty(false);
    setNameInput(name ?? doc.name ?? "untitled");
    setSelected(new Set());
    setActiveRoutine(doc.routines.find((r) => r.name === "main") ? "main" : doc.routines[0]?.name ?? "main");
    setConflict(null);
    showSoon();
    if (doc.routines.some((r) => needsLayout(r.nodes))) {
      // Nodes without positions (a program written by hand or by a tool) are laid out on open.
      withLayout(doc, typeInfoRef.current)
        .then((laid) => {
          if (programRef.current !== doc) return;
          setProgram(laid);
          showSoon();
        })
        .catch(() => undefined);
    }
  }, [showSoon]);

  // ------------------------------------------------------------------ start-up
  useEffect(() => {
    api.catalog().then(setCatalog).catch((e: Error) => setCatalogError(e.message));
    api.cells().then(setCells).catch(() => undefined);
    api
      .scenes()
      .then(setScenes)
      .catch(() => undefined)
      .finally(() => setScenesLoaded(true));
    api
      .programs()
      .then(async (list) => {
        setPrograms(list.programs);
        const wanted = new URLSearchParams(window.location.search).get("program");
        const names = list.programs.map((p) => p.name);
        const pick = wanted && names.includes(wanted) ? wanted : list.default ?? names[0];
        if (pick) {
          const s = await api.program(pick);
          loadDocument(s.program as unknown as ProgramDoc, s.name, s.revision);
        }
      })
      .catch((e: Error) => setMessage({ kind: "error", text: `cannot list programs: ${e.message}` }));
  }, [loadDocument]);

  useEffect(() => {
    // Cards grow once the catalog names their ports: show the routine again.
    if (catalog) showSoon();
  }, [catalog, showSoon]);

  const refreshPrograms = useCallback(() => api.programs().then((l) => setPrograms(l.programs)).catch(() => undefined), []);

  // ------------------------------------------------------------------ compile as you edit
  useEffect(() => {
    let cancelled = false;
    setCompileState("compiling");
    const h = setTimeout(() => {
      api
        .compile(program)
        .then((r) => {
          if (cancelled) return;
          setDiagnostics(r.diagnostics);
          setCompileState(r.ok ? "ok" : "errors");
        })
        .catch((e: ApiError) => {
          if (cancelled) return;
          setCompileState(e.status === 503 ? "unavailable" : "errors");
          if (e.status !== 503) setDiagnostics([{ severity: "error", code: "E_FORMAT", routine: null, node: null, port: null, message: e.message }]);
        });
    }, 300);
    return () => {
      cancelled = true;
      clearTimeout(h);
    };
  }, [program]);

  const diagByNode = useMemo(() => {
    const m = new Map<string, Diagnostic[]>();
    for (const d of diagnostics) {
      if (!d.node) continue;
      const k = `${d.routine ?? ""}/${d.node}`;
      m.set(k, [...(m.get(k) ?? []), d]);
    }
    return m;
  }, [diagnostics]);

  // ------------------------------------------------------------------ canvas model
  const rfNodes: KiloNode[] = useMemo(() => {
    if (!routine) return [];
    return routine.nodes.map((n, i) => {
      const info = typeInfo.get(n.type);
      const key = `${routine.name}/${n.id}`;
      let state: FlowNodeData["state"] = "";
      if (run.error && run.error.routine === routine.name && run.error.node === n.id && run.status === "failed") state = "failed";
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
          label: n.label,
          family: info?.family ?? "unknown",
          ports: nodePorts(n, info, program),
          entry: n.type === "RoutineEntry" || n.type === "PlanRoutineEntry" || info?.allowed_in === "entry",
          unknown: !info && !!catalog,
          diagnostics: diagByNode.get(key) ?? [],
          state,
          summary: summarize(n.params),
        },
      };
    });
  }, [routine, typeInfo, selected, measured, program, diagByNode, run, catalog]);

  const rfEdges: KiloEdge[] = useMemo(() => {
    if (!routine) return [];
    const infoOf = (n: ProgramNode) => typeInfo.get(n.type);
    const byId = new Map(routine.nodes.map((n) => [n.id, n]));
    const portsOf = new Map(routine.nodes.map((n) => [n.id, nodePorts(n, infoOf(n), program)]));
    const box = (n: ProgramNode) => {
      const m = measured[`${routine.name}/${n.id}`] ?? estimatedSize(n, portsOf.get(n.id) ?? []);
      const [x, y] = n.position ?? [0, 0];
      return { x, y, w: m.width || NODE_WIDTH, h: m.height };
    };
    const back = backEdges(
      routine.nodes.map((n) => ({ id: n.id, width: 0, height: 0, ports: (portsOf.get(n.id) ?? []).map((p) => p.name), entry: n.type === "RoutineEntry" || n.type === "PlanRoutineEntry" })),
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
          dims[`${activeRoutine}/${c.id}`] = c.dimensions;
        }
      }
      if (sel) setSelected(sel);
      if (Object.keys(dims).length) setMeasured((m) => ({ ...m, ...dims }));
      if (moves.length) {
        if (!dragSnapshot.current) dragSnapshot.current = programRef.current;
        const done = moves.every((m) => !m.dragging);
        editRoutine((r) => {
          for (const m of moves) {
            const n = r.nodes.find((x) => x.id === m.id);
            if (n) n.position = [Math.round(m.x), Math.round(m.y)];
          }
        }, true);
        if (done && dragSnapshot.current) {
          past.current.push(dragSnapshot.current);
          future.current = [];
          dragSnapshot.current = null;
        }
      }
      if (removes.length) {
        editRoutine((r) => {
          r.nodes = r.nodes.filter((n) => !removes.includes(n.id));
          r.edges = r.edges.filter((e) => !removes.includes(e.from) && !removes.includes(e.to));
        });
        setSelected((s) => new Set([...s].filter((x) => !removes.includes(x))));
      }
    },
    [selected, editRoutine, activeRoutine],
  );

  const onNodeDragStop = useCallback(() => {
    if (dragSnapshot.current) {
      past.current.push(dragSnapshot.current);
      future.current = [];
      dragSnapshot.current = null;
    }
  }, []);

  const onEdgesChange = useCallback(
    (changes: EdgeChange[]) => {
      const removes = changes.filter((c) => c.type === "remove").map((c) => c.id);
      if (removes.length) editRoutine((r) => (r.edges = r.edges.filter((e) => !removes.includes(`${e.from}:${e.port}`))));
    },
    [editRoutine],
  );

  const onConnect = useCallback(
    (c: Connection) => {
      if (!c.source || !c.target || !c.sourceHandle) return;
      editRoutine((r) => {
        r.edges = r.edges.filter((e) => !(e.from === c.source && e.port === c.sourceHandle));
        r.edges.push({ from: c.source, port: c.sourceHandle as string, to: c.target });
      });
    },
    [editRoutine],
  );

  const addNode = useCallback(
    (type: string, at?: { x: number; y: number }) => {
      const info = typeInfo.get(type);
      editRoutine((r) => {
        const id = freshId(type, new Set(r.nodes.map((n) => n.id)));
        const pos = at ?? rf.screenToFlowPosition({ x: window.innerWidth / 2, y: window.innerHeight / 2 });
        r.nodes.push({ id, type, params: {}, position: [Math.round(pos.x), Math.round(pos.y)], label: info?.title });
        setSelected(new Set([id]));
      });
    },
    [editRoutine, rf, typeInfo],
  );

  const onDrop = useCallback(
    (ev: React.DragEvent) => {
      ev.preventDefault();
      const type = ev.dataTransfer.getData("application/kilobot-node") || ev.dataTransfer.getData("text/plain");
      if (!type || !typeInfo.has(type)) return;
      addNode(type, rf.screenToFlowPosition({ x: ev.clientX, y: ev.clientY }));
    },
    [addNode, rf, typeInfo],
  );

  /** Lay out the open routine (undoable), with the cards' measured sizes. */
  const layoutActive = useCallback(async () => {
    const doc = programRef.current;
    const r = doc.routines.find((x) => x.name === activeRoutine);
    if (!r) return;
    const pos = await layoutRoutine(doc, r, typeInfo, (n, ports) => measured[`${r.name}/${n.id}`] ?? estimatedSize(n, ports));
    editRoutine((rr) => {
      for (const n of rr.nodes) n.position = pos.get(n.id) ?? n.position;
    });
    showSoon();
  }, [activeRoutine, typeInfo, measured, editRoutine, showSoon]);

  // ------------------------------------------------------------------ copy / paste / keys
  const copy = useCallback(() => {
    if (!routine) return;
    const nodes = routine.nodes.filter((n) => selected.has(n.id));
    const ids = new Set(nodes.map((n) => n.id));
    clipboard.current = { nodes: clone(nodes), edges: clone(routine.edges.filter((e) => ids.has(e.from) && ids.has(e.to))) };
  }, [routine, selected]);

  const paste = useCallback(() => {
    const cb = clipboard.current;
    if (!cb || cb.nodes.length === 0) return;
    editRoutine((r) => {
      const taken = new Set(r.nodes.map((n) => n.id));
      const map = new Map<string, string>();
      for (const n of cb.nodes) {
        const id = freshId(n.type, taken);
        taken.add(id);
        map.set(n.id, id);
        const pos = n.position ?? [0, 0];
        r.nodes.push({ ...clone(n), id, position: [pos[0] + 40, pos[1] + 40] });
      }
      for (const e of cb.edges) r.edges.push({ ...e, from: map.get(e.from)!, to: map.get(e.to)! });
      setSelected(new Set(map.values()));
    });
  }, [editRoutine]);

  const deleteSelected = useCallback(() => {
    const ids = [...selected];
    if (!ids.length) return;
    editRoutine((r) => {
      r.nodes = r.nodes.filter((n) => !ids.includes(n.id));
      r.edges = r.edges.filter((e) => !ids.includes(e.from) && !ids.includes(e.to));
    });
    setSelected(new Set());
  }, [selected, editRoutine]);

  // ------------------------------------------------------------------ save / load
  const save = useCallback(
    async (overwriteRevision?: number) => {
      const name = nameInput.trim();
      const rev = overwriteRevision ?? (name === storedName ? revision : 0);
      try {
        const s = await api.save(name, { ...programRef.current, name }, rev);
        setStoredName(s.name);
        setRevision(s.revision);
        setDirty(false);
        setConflict(null);
        setMessage({ kind: "info", text: `saved ${s.name} (revision ${s.revision})` });
        refreshPrograms();
      } catch (e) {
        const err = e as ApiError;
        if (err.status === 409) {
          const d = err.detail as { current_revision?: number };
          setConflict(d?.current_revision ?? 0);
        }
        setMessage({ kind: "error", text: `not saved: ${err.message}` });
      }
    },
    [nameInput, storedName, revision, refreshPrograms],
  );

  const openProgram = useCallback(
    async (name: string) => {
      if (dirty && !window.confirm("Discard unsaved changes?")) return;
      try {
        const s = await api.program(name);
        loadDocument(s.program as unknown as ProgramDoc, s.name, s.revision);
      } catch (e) {
        setMessage({ kind: "error", text: (e as Error).message });
      }
    },
    [dirty, loadDocument],
  );

  const exportProgram = () => {
    const blob = new Blob([JSON.stringify({ ...program, name: nameInput }, null, 2)], { type: "application/json" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `${nameInput || "program"}.json`;
    a.click();
    URL.revokeObjectURL(a.href);
  };
  const importProgram = (f: File) => {
    f.text().then((t) => {
      try {
        const doc = JSON.parse(t) as ProgramDoc;
        if (!doc || typeof doc !== "object" || !Array.isArray(doc.routines)) throw new Error("not a KiloBot program (no routines)");
        loadDocument(doc, null, 0);
        setNameInput(doc.name || f.name.replace(/\.json$/, ""));
        setDirty(true);
        setMessage({ kind: "info", text: `imported ${f.name}; save it to keep it` });
      } catch (e) {
        setMessage({ kind: "error", text: `cannot import ${f.name}: ${(e as Error).message}` });
      }
    });
  };

  useEffect(() => {
    const onKey = (e: KeyboardEvent) => {
      const t = e.target as HTMLElement;
      if (t && (t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.tagName === "SELECT")) return;
      const mod = e.ctrlKey || e.metaKey;
      if (mod && e.key.toLowerCase() === "z" && !e.shiftKey) { e.preventDefault(); undo(); }
      else if (mod && (e.key.toLowerCase() === "y" || (e.key.toLowerCase() === "z" && e.shiftKey))) { e.preventDefault(); redo(); }
      else if (mod && e.key.toLowerCase() === "c") copy();
      else if (mod && e.key.toLowerCase() === "v") paste();
      else if (mod && e.key.toLowerCase() === "s") { e.preventDefault(); void save(); }
      else if (mod && e.key.toLowerCase() === "a") { e.preventDefault(); setSelected(new Set(routine?.nodes.map((n) => n.id) ?? [])); }
      else if (!mod && e.key === "f") showRoutine();
      else if (!mod && e.key === "l") void layoutActive();
    };
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [undo, redo, copy, paste, save, showRoutine, layoutActive, routine]);

  // ------------------------------------------------------------------ routines
  const addRoutine = (kind: "routine" | "plan") => {
    const name = newRoutine.trim();
    if (!/^[A-Za-z_][A-Za-z0-9_]*$/.test(name) || program.routines.some((r) => r.name === name)) {
      setMessage({ kind: "error", text: `routine name ${JSON.stringify(name)} is empty, invalid or taken` });
      return;
    }
    const next = clone(program);
    next.routines.push({
      name,
      kind,
      nodes: [
        { id: "entry", type: kind === "plan" ? "PlanRoutineEntry" : "RoutineEntry", position: [0, 0] },
        { id: "exit", type: "RoutineExit", position: [0, 200] },
      ],
      edges: [{ from: "entry", port: "next", to: "exit" }],
    });
    commit(next);
    setActiveRoutine(name);
    setNewRoutine("");
  };
  const removeRoutine = (name: string) => {
    if (name === "main" || !window.confirm(`Delete routine ${name}?`)) return;
    const next = clone(program);
    next.routines = next.routines.filter((r) => r.name !== name);
    commit(next);
    setActiveRoutine("main");
  };

  // ------------------------------------------------------------------ selection, params, 3D
  const selNode = selected.size === 1 && routine ? routine.nodes.find((n) => selected.has(n.id)) : undefined;
  const selInfo = selNode ? typeInfo.get(selNode.type) : undefined;

  const setParams = useCallback(
    (id: string, params: Record<string, Json>, routineName?: string) => {
      const next = clone(programRef.current);
      const r = next.routines.find((x) => x.name === (routineName ?? activeRoutine));
      const n = r?.nodes.find((x) => x.id === id);
      if (!n) return;
      n.params = params;
      commit(next);
    },
    [activeRoutine, commit],
  );
  const setNodeField = (id: string, field: "label" | "comment", value: string) =>
    editRoutine((r) => {
      const n = r.nodes.find((x) => x.id === id);
      if (n) n[field] = value || undefined;
    });

  const cellInfo = cells.find((c) => c.name === program.cell);
  const choices = useMemo(
    () => ({
      routine: program.routines.filter((r) => r.name !== activeRoutine).map((r) => r.name),
      srv_id: ["camera", "robot", ...(cellInfo?.devices ?? [])],
      var: Object.keys(program.variables ?? {}),
      counter_var: Object.keys(program.variables ?? {}),
      object_type: [...new Set(scenes.filter((s) => s.cells?.includes(program.cell)).flatMap((s) => s.object_types ?? []))],
      frame: cellInfo?.frames ?? ["world"],
    }),
    [program.routines, program.variables, activeRoutine, cellInfo, scenes, program.cell],
  );
  const selTarget = selInfo ? targetParams(selInfo.params_schema)[0] : undefined;
  const selKey = selNode ? `${activeRoutine}/${selNode.id}/${JSON.stringify(selTarget ? selNode.params?.[selTarget.name] ?? null : null)}` : "";
  const lastSelectKey = useRef("");
  useEffect(() => {
    if (!show3d) return;
    const id = selNode?.id ?? null;
    const key = selKey || "none";
    if (key === lastSelectKey.current) return;
    lastSelectKey.current = key;
    api
      .select({
        cell: program.cell,
        routine: activeRoutine,
        node: selTarget ? id : null,
        param: selTarget?.name ?? null,
        kind: selTarget?.kind ?? "none",
        value: (selTarget && selNode ? selNode.params?.[selTarget.name] : null) ?? null,
      })
      .catch(() => undefined);
  }, [selKey, selNode, selTarget, program.cell, activeRoutine, show3d]);

  // The 3D view's messages: gizmo drags edit the node's parameter.
  useEffect(() => {
    let ws: WebSocket | null = null;
    let stop = false;
    let retry: ReturnType<typeof setTimeout> | undefined;
    const connect = () => {
      ws = new WebSocket(wsUrl("api/scene/events"));
      ws.onopen = () => setSceneConnected(true);
      ws.onclose = () => {
        setSceneConnected(false);
        if (!stop) retry = setTimeout(connect, 2000);
      };
      ws.onmessage = (m) => {
        const msg = JSON.parse(m.data as string) as { type: string; routine?: string; node?: string; param?: string; value?: Json };
        if (msg.type === "param_edited" && msg.node && msg.param) {
          const doc = programRef.current;
          const r = doc.routines.find((x) => x.name === msg.routine) ?? doc.routines.find((x) => x.nodes.some((n) => n.id === msg.node));
          const n = r?.nodes.find((x) => x.id === msg.node);
          if (r && n) {
            lastSelectKey.current = `${r.name}/${n.id}/${JSON.stringify(msg.value ?? null)}`;
            setParams(n.id, { ...(n.params ?? {}), [msg.param]: msg.value as Json }, r.name);
          }
        }
      };
    };
    connect();
    return () => {
      stop = true;
      clearTimeout(retry);
      ws?.close();
    };
  }, [setParams]);

  const teach = async (kind: "pose" | "joints", path: string[]) => {
    if (!selNode) return;
    try {
      const params = clone(selNode.params ?? {}) as Record<string, Json>;
      let cur: Record<string, Json> = params;
      for (const k of path.slice(0, -1)) {
        if (!cur[k] || typeof cur[k] !== "object") cur[k] = {};
        cur = cur[k] as Record<string, Json>;
      }
      // A pose given in a frame of the cell is taught in that frame.
      const old = cur[path[path.length - 1]];
      const frame = old && typeof old === "object" && !Array.isArray(old) && typeof old.frame === "string" ? old.frame : undefined;
      const j = await api.joints(program.cell, frame);
      const value = (kind === "pose" ? j.tcp_pose : j.positions) as Json;
      cur[path[path.length - 1]] = value;
      setParams(selNode.id, params);
      setMessage({ kind: "info", text: `taught ${path.join(".")} from the robot (${j.source})` });
    } catch (e) {
      setMessage({ kind: "error", text: `teach failed: ${(e as Error).message}` });
    }
  };

  const focusNode = useCallback(
    (routineName: string | null | undefined, nodeId: string | null | undefined) => {
      if (routineName && program.routines.some((r) => r.name === routineName)) setActiveRoutine(routineName);
      if (!nodeId) return;
      setSelected(new Set([nodeId]));
      setTimeout(() => {
        const r = programRef.current.routines.find((x) => x.name === (routineName ?? activeRoutine));
        const n = r?.nodes.find((x) => x.id === nodeId);
        if (n?.position) rf.setCenter(n.position[0] + NODE_WIDTH / 2, n.position[1] + 40, { zoom: Math.max(rf.getZoom(), 1), duration: 300 });
      }, 30);
    },
    [program.routines, rf, activeRoutine],
  );

  // ------------------------------------------------------------------ runs
  // Run events are applied in batches (at most ~10 renders a second), however fast they come.
  const pending = useRef<(RunEvent | ServerMessage)[]>([]);
  const flushTimer = useRef<ReturnType<typeof setTimeout> | null>(null);
  const flushEvents = useCallback(() => {
    flushTimer.current = null;
    const batch = pending.current;
    pending.current = [];
    if (!batch.length) return;
    setRun((s) => batch.reduce(reduceRun, s));
    if (batch.some((e) => e.type === "run_ended" && e.status === "failed")) setBottomTab("problems");
    if (follow) {
      const last = [...batch].reverse().find((e) => e.type === "node_entered");
      if (last && last.type === "node_entered") {
        const r = last.routine;
        setActiveRoutine((cur) => (programRef.current.routines.some((x) => x.name === r) ? r : cur));
        // Keep the running node in sight: pan (at the same zoom) when it is off screen.
        const n = programRef.current.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === last.node);
        const box = flowRef.current?.getBoundingClientRect();
        if (n?.position && box) {
          const [x, y] = n.position;
          const a = rf.flowToScreenPosition({ x, y });
          const b = rf.flowToScreenPosition({ x: x + NODE_WIDTH, y: y + 80 });
          if (a.x < box.left || a.y < box.top + 40 || b.x > box.right || b.y > box.bottom) {
            void rf.setCenter(x + NODE_WIDTH / 2, y + 60, { zoom: rf.getZoom(), duration: 200 });
          }
        }
      }
    }
  }, [follow, rf]);
  const handleEvent = useCallback(
    (ev: RunEvent | ServerMessage) => {
      pending.current.push(ev);
      if (flushTimer.current === null) flushTimer.current = setTimeout(flushEvents, 100);
    },
    [flushEvents],
  );

  const startRun = async () => {
    wsRef.current?.close();
    setRun({ ...idleRun(), status: "starting" });
    setBottomTab("trace");
    try {
      const info = await api.startRun({ program: { ...program, name: nameInput }, scene: scene || null, preplan, time_scale: timeScale, seed: 0 });
      setRun((s) => ({ ...s, id: info.run_id, status: "running" }));
      const ws = new WebSocket(wsUrl(`api/runs/${info.run_id}/events`));
      wsRef.current = ws;
      ws.onmessage = (m) => handleEvent(JSON.parse(m.data as string) as RunEvent | ServerMessage);
      ws.onclose = () => {
        if (flushTimer.current !== null) clearTimeout(flushTimer.current);
        flushEvents();
        api
          .run(info.run_id)
          .then((r) => setRun((s) => ({ ...s, result: r.result ?? null, status: (r.status as RunStatus) ?? s.status, plans: mergePlans(s.plans, r.result) })))
          .catch(() => undefined);
      };
    } catch (e) {
      const err = e as ApiError;
      setRun((s) => ({ ...s, status: "failed", error: { message: err.message } }));
      setMessage({ kind: "error", text: `run not started: ${err.message}` });
      setBottomTab("problems");
    }
  };
  const control = async (a: "stop" | "pause" | "resume" | "step") => {
    if (!run.id) return;
    try {
      const info = await api.control(run.id, a);
      setRun((s) => (["finished", "failed", "stopped"].includes(s.status) ? s : { ...s, status: info.status as RunStatus }));
    } catch (e) {
      setMessage({ kind: "error", text: (e as Error).message });
    }
  };
  const running = run.status === "running" || run.status === "paused" || run.status === "starting";

  // ------------------------------------------------------------------ palette
  const palette = useMemo(() => {
    const q = search.trim().toLowerCase();
    const groups = new Map<string, NodeTypeInfo[]>();
    for (const fam of catalog?.families ?? []) groups.set(fam, []);
    for (const t of catalog?.node_types ?? []) {
      if (t.allowed_in === "entry") continue;
      if (q && !`${t.type} ${t.title} ${t.doc} ${t.family}`.toLowerCase().includes(q)) continue;
      if (!groups.has(t.family)) groups.set(t.family, []);
      groups.get(t.family)!.push(t);
    }
    return [...groups.entries()].filter(([, v]) => v.length > 0);
  }, [catalog, search]);

  const errors = diagnostics.filter((d) => d.severity === "error").length;
  const warnings = diagnostics.length - errors;

  return (
    <div className="app" style={{ "--side-w": `${sizes.side}px`, "--bottom-h": `${sizes.bottom}px` } as React.CSSProperties}>
      <header className="toolbar">
        <span className="brand">KiloBot IDE</span>
        <select data-testid="program-select" value={storedName ?? ""} onChange={(e) => e.target.value && openProgram(e.target.value)}>
          <option value="">— open a program —</option>
          {programs.map((p) => (
            <option key={p.name} value={p.name}>
              {p.name}
            </option>
          ))}
        </select>
        <input data-testid="program-name" className="name" value={nameInput} onChange={(e) => setNameInput(e.target.value)} title="Program name (saving under a new name makes a copy)" />
        <span className="muted" data-testid="revision">
          rev {revision}
          {dirty ? " •" : ""}
        </span>
        <button data-testid="save" onClick={() => save()} title="Save (Ctrl+S)">Save</button>
        <button data-testid="new" onClick={() => loadDocument(emptyProgram("untitled", program.cell), null, 0)}>New</button>
        <label className="button">
          Import
          <input type="file" accept=".json,application/json" data-testid="import" hidden onChange={(e) => e.target.files?.[0] && importProgram(e.target.files[0])} />
        </label>
        <button data-testid="export" onClick={exportProgram}>Export</button>
        <span className="sep" />
        <button data-testid="undo" onClick={undo} title="Undo (Ctrl+Z)">↶</button>
        <button data-testid="redo" onClick={redo} title="Redo (Ctrl+Shift+Z)">↷</button>
        <button onClick={copy} title="Copy (Ctrl+C)">Copy</button>
        <button onClick={paste} title="Paste (Ctrl+V)">Paste</button>
        <button data-testid="delete" onClick={deleteSelected} title="Delete (Del)">Delete</button>
        <button data-testid="fit" onClick={showRoutine} title="Show the routine (F); a long one is shown from its top at a readable zoom">Fit</button>
        <button data-testid="layout" onClick={() => void layoutActive()} title="Arrange the routine's nodes top to bottom (L); undo restores them">Layout</button>
        <span className="sep" />
        <select data-testid="scene-select" data-loaded={scenesLoaded ? "1" : "0"} value={scene} onChange={(e) => setScene(e.target.value)} title="Scene simulated by the run">
          <option value="">default scene</option>
          {scenes
            .filter((s) => s.cells?.includes(program.cell) && !s.error)
            .map((s) => (
              <option key={s.name} value={s.name} title={`${s.description} (${s.source})`}>
                {s.name}
                {s.source === "shipped" ? "" : ` · ${s.source}`}
              </option>
            ))}
        </select>
        <label title="Plan the next plan-routine while the robot moves">
          <input type="checkbox" data-testid="preplan" checked={preplan} onChange={(e) => setPreplan(e.target.checked)} /> pre-plan
        </label>
        <label title="Time factor of the simulation: 1 real time, 0.5 twice as fast, 0 as fast as possible">
          ×<input type="number" className="short" min={0} step={0.25} value={timeScale} data-testid="time-scale" onChange={(e) => setTimeScale(Math.max(0, parseFloat(e.target.value) || 0))} />
        </label>
        <button data-testid="run" className="primary" disabled={running} onClick={startRun}>▶ Run</button>
        <button data-testid="pause" disabled={run.status !== "running"} onClick={() => control("pause")}>❚❚</button>
        <button data-testid="resume" disabled={run.status !== "paused"} onClick={() => control("resume")}>⏵</button>
        <button data-testid="step" disabled={!running} onClick={() => control("step")}>Step</button>
        <button data-testid="stop" disabled={!running} onClick={() => control("stop")}>■ Stop</button>
        <span className={`status status-${run.status}`} data-testid="run-status">{run.status}</span>
      </header>
      {message && (
        <div className={`message ${message.kind}`} data-testid="message" onClick={() => setMessage(null)}>
          {message.text}
          {conflict !== null && (
            <>
              {" "}
              <button data-testid="conflict-reload" onClick={() => storedName && openProgram(storedName)}>Reload theirs</button>
              <button data-testid="conflict-overwrite" onClick={() => save(conflict)}>Overwrite with mine</button>
            </>
          )}
        </div>
      )}
      <aside className="palette" data-testid="palette">
        <input data-testid="palette-search" placeholder="Search nodes…" value={search} onChange={(e) => setSearch(e.target.value)} />
        {catalogError && <div className="error">Node catalog unavailable: {catalogError}</div>}
        {palette.map(([fam, types]) => (
          <div key={fam} className="family">
            <div className="family-name">{fam}</div>
            {types.map((t) => {
              const allowed = t.allowed_in === "any" || (t.allowed_in === "plan" ? routine?.kind === "plan" : routine?.kind !== "plan") || (t.motion && routine?.kind !== "plan");
              return (
                <div
                  key={t.type}
                  className={`palette-item fam-${fam} ${allowed ? "" : "dim"}`}
                  data-testid={`palette-${t.type}`}
                  draggable
                  title={t.doc}
                  onDragStart={(e) => {
                    e.dataTransfer.setData("application/kilobot-node", t.type);
                    e.dataTransfer.setData("text/plain", t.type);
                    e.dataTransfer.effectAllowed = "copy";
                  }}
                  onDoubleClick={() => addNode(t.type)}
                >
                  {t.title}
                </div>
              );
            })}
          </div>
        ))}
      </aside>
      <main className="canvas">
        <div className="tabs" data-testid="routine-tabs">
          {program.routines.map((r) => (
            <div key={r.name} className={`tab ${r.name === routine?.name ? "active" : ""} ${r.kind}`} data-testid={`tab-${r.name}`} onClick={() => { setActiveRoutine(r.name); setSelected(new Set()); showSoon(); }}>
              {r.kind === "plan" ? "⚙ " : ""}
              {r.name}
              {diagnostics.some((d) => d.routine === r.name && d.severity === "error") && <span className="dot" />}
              {r.name !== "main" && (
                <span className="close" title="delete routine" onClick={(e) => { e.stopPropagation(); removeRoutine(r.name); }}>×</span>
              )}
            </div>
          ))}
          <input data-testid="new-routine-name" placeholder="new routine" value={newRoutine} onChange={(e) => setNewRoutine(e.target.value)} />
          <button data-testid="add-routine" onClick={() => addRoutine("routine")}>+ routine</button>
          <button data-testid="add-plan-routine" onClick={() => addRoutine("plan")}>+ plan-routine</button>
          <label className="follow"><input type="checkbox" checked={follow} onChange={(e) => setFollow(e.target.checked)} /> follow run</label>
        </div>
        <div className="flow" ref={flowRef} data-testid="canvas" onDrop={onDrop} onDragOver={(e) => { e.preventDefault(); e.dataTransfer.dropEffect = "copy"; }}>
          <RunBanner run={run} onFocus={focusNode} />
          <ReactFlow
            nodes={rfNodes}
            edges={rfEdges}
            nodeTypes={nodeTypes}
            onNodesChange={onNodesChange}
            onEdgesChange={onEdgesChange}
            onConnect={onConnect}
            onNodeDragStop={onNodeDragStop}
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
      </main>
      <Splitter dir="col" testid="split-side" onStart={() => (sizesAtPress.current = sizes)} onMove={(d) => setSizes((z) => ({ ...z, side: Math.min(900, Math.max(280, sizesAtPress.current.side - d)) }))} />
      <Splitter dir="row" testid="split-bottom" onStart={() => (sizesAtPress.current = sizes)} onMove={(d) => setSizes((z) => ({ ...z, bottom: Math.min(window.innerHeight - 200, Math.max(80, sizesAtPress.current.bottom - d)) }))} />
      <aside className="side" ref={sideRef} style={{ "--viewer-h": `${Math.round(sizes.viewer * 100)}%` } as React.CSSProperties}>
        <section className="params" data-testid="params">
          {selNode ? (
            <>
              <h3>
                {selInfo?.title ?? selNode.type} <span className="muted">{selNode.id}</span>
              </h3>
              {selInfo?.doc && <p className="doc">{selInfo.doc}</p>}
              <div className="field">
                <span className="field-name">label</span>
                <input data-testid="node-label" value={selNode.label ?? ""} onChange={(e) => setNodeField(selNode.id, "label", e.target.value)} />
              </div>
              {selInfo ? (
                <ParamForm
                  key={`${activeRoutine}/${selNode.id}`}
                  schema={selInfo.params_schema}
                  params={(selNode.params ?? {}) as Record<string, Json>}
                  onChange={(p) => setParams(selNode.id, p)}
                  onTeach={teach}
                  onFocusPose={() => setShow3d(true)}
                  choices={choices}
                />
              ) : (
                <div className="error">Unknown node type {selNode.type}.</div>
              )}
              <div className="field">
                <span className="field-name">comment</span>
                <textarea value={selNode.comment ?? ""} onChange={(e) => setNodeField(selNode.id, "comment", e.target.value)} />
              </div>
            </>
          ) : (
            <ProgramPanel program={program} cells={cells} routine={activeRoutine} selectedCount={selected.size} onChange={commit} />
          )}
        </section>
        {show3d && !big3d && (
          <Splitter
            dir="row"
            testid="split-viewer"
            onStart={() => (sizesAtPress.current = sizes)}
            onMove={(d) => {
              const h = sideRef.current?.clientHeight ?? 800;
              setSizes((z) => ({ ...z, viewer: Math.min(0.85, Math.max(0.2, sizesAtPress.current.viewer - d / h)) }));
            }}
          />
        )}
        <section className={`viewer ${big3d && show3d ? "big" : ""} ${show3d ? "" : "hidden"}`}>
          <div className="viewer-head">
            3D view {sceneConnected ? "" : "(connecting…)"}
            <span>
              {show3d && <button data-testid="enlarge-3d" onClick={() => setBig3d(!big3d)}>{big3d ? "dock" : "enlarge"}</button>}{" "}
              <button onClick={() => setShow3d(!show3d)}>{show3d ? "hide" : "show"}</button>
            </span>
          </div>
          {show3d && (
            <div className="viewer-body">
              <iframe title="3D view" data-testid="viewer3d" src="viser/" />
            </div>
          )}
        </section>
      </aside>
      <footer className="bottom">
        <div className="tabs">
          {(["problems", "trace", "log", "variables", "timeline"] as const).map((t) => (
            <div key={t} className={`tab ${bottomTab === t ? "active" : ""}`} data-testid={`bottom-${t}`} onClick={() => setBottomTab(t)}>
              {t === "problems" ? `Problems (${errors} errors, ${warnings} warnings)` : t}
            </div>
          ))}
          <span className={`compile compile-${compileState}`} data-testid="compile-state">
            {compileState === "unavailable" ? "compiler unavailable" : compileState}
          </span>
        </div>
        <div className="bottom-body">
          {bottomTab === "problems" && (
            <ul className="problems" data-testid="problems">
              {run.error && (
                <li className="problem error run-error" data-testid="run-error" onClick={() => focusNode(run.error?.routine, run.error?.node)}>
                  <b>run failed</b> {run.error.code ? `${run.error.code}: ` : ""}
                  {run.error.routine ? `${run.error.routine}/${run.error.node}: ` : ""}
                  {run.error.message}
                </li>
              )}
              {diagnostics.length === 0 && !run.error && <li className="muted">No problems.</li>}
              {diagnostics.map((d, i) => (
                <li key={i} className={`problem ${d.severity}`} data-testid="problem" data-code={d.code} data-node={d.node ?? ""} onClick={() => focusNode(d.routine, d.node)}>
                  <span className="code">{d.code}</span> {d.routine ? <span className="where">{d.routine}{d.node ? `/${d.node}` : ""}{d.port ? `:${d.port}` : ""}</span> : null} {d.message}
                </li>
              ))}
            </ul>
          )}
          {bottomTab === "trace" && (
            <div>
              <div className="muted">
                {run.id ? `run ${run.id}: ${run.status}, t = ${run.t.toFixed(2)} s, ${run.trace.length} steps` : "No run yet: press Run."}
              </div>
              <ol className="trace" data-testid="trace">
                {run.trace.slice(-300).map((k, i) => (
                  <li key={i} data-testid="trace-item" onClick={() => focusNode(k.split("/")[0], k.split("/")[1])}>{k}</li>
                ))}
              </ol>
              <SafeStatePanel result={run.result} />
              {run.result && <pre className="result" data-testid="run-result">{JSON.stringify(run.result, null, 2)}</pre>}
            </div>
          )}
          {bottomTab === "log" && (
            <ul className="log" data-testid="log">
              {run.log.map((l, i) => (
                <li key={i} className={`log-${l.level}`}>
                  <span className="muted">{l.t.toFixed(2)}s</span> [{l.level}] {l.node ? <a onClick={() => focusNode(l.routine, l.node)}>{l.routine}/{l.node}</a> : null} {l.text}
                </li>
              ))}
            </ul>
          )}
          {bottomTab === "variables" && (
            <table className="vars" data-testid="variables">
              <tbody>
                {Object.entries(run.variables).sort().map(([k, v]) => (
                  <tr key={k} data-testid={`var-${k}`}>
                    <td>{k}</td>
                    <td><code>{JSON.stringify(v).slice(0, 300)}</code></td>
                  </tr>
                ))}
              </tbody>
            </table>
          )}
          {bottomTab === "timeline" && <Timeline rows={run.plans} now={run.t} />}
        </div>
      </footer>
    </div>
  );
}

function ProgramPanel(props: { program: ProgramDoc; cells: CellInfo[]; routine: string; selectedCount: number; onChange: (p: ProgramDoc) => void }) {
  const { program } = props;
  const [vars, setVars] = useState<string | null>(null);
  const [bad, setBad] = useState(false);
  const cell = props.cells.find((c) => c.name === program.cell);
  const sources = [...new Set(props.cells.map((c) => c.source))];
  const routine = program.routines.find((r) => r.name === props.routine);
  const budget = typeof routine?.plan_budget_s === "number" ? routine.plan_budget_s : undefined;
  const setBudget = (v: number | undefined) =>
    props.onChange({
      ...program,
      routines: program.routines.map((r) => {
        if (r.name !== props.routine) return r;
        const { plan_budget_s: _old, ...rest } = r;
        void _old;
        return v === undefined ? rest : { ...rest, plan_budget_s: v };
      }) as ProgramDoc["routines"],
    });
  return (
    <div data-testid="program-panel">
      <h3>Program</h3>
      {props.selectedCount > 1 && <p className="muted">{props.selectedCount} nodes selected.</p>}
      <div className="field">
        <span className="field-name">cell</span>
        <select data-testid="program-cell" value={program.cell} onChange={(e) => props.onChange({ ...program, cell: e.target.value })}>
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
        <span className="field-name">variables (JSON)</span>
        <textarea
          className={bad ? "bad" : ""}
          data-testid="program-variables"
          rows={6}
          value={vars ?? JSON.stringify(program.variables ?? {}, null, 1)}
          onChange={(e) => {
            setVars(e.target.value);
            try {
              const v = JSON.parse(e.target.value);
              if (v && typeof v === "object" && !Array.isArray(v)) {
                setBad(false);
                props.onChange({ ...program, variables: v });
              } else setBad(true);
            } catch {
              setBad(true);
            }
          }}
          onBlur={() => setVars(null)}
        />
        <div className="help">User variables and their initial values.</div>
      </div>
      <p className="muted">Select a node to edit its parameters. Drag nodes from the palette; connect an out-port (bottom) to a node's in-port (top). Red ports and dashed red edges are exceptions; purple edges loop back up. Layout (L) arranges the routine, Fit (F) shows it. Drag the panels' edges to resize them.</p>
    </div>
  );
}

const miniColor = (n: { data?: Record<string, unknown> }) => {
  const st = n.data?.state;
  if (st === "active") return "#1f9d55";
  if (st === "failed") return "#c62828";
  const fam = String(n.data?.family ?? "");
  return ({ control: "#b9a6f0", variables: "#9fd8b6", services: "#f2c48a", motion: "#9dbcf2", picking: "#e8a0bd" } as Record<string, string>)[fam] ?? "#c3c8d4";
};

/** What the run is doing, in one line over the canvas; a failure names the node (click: show it). */
function RunBanner(props: { run: RunState; onFocus: (routine: string | null | undefined, node: string | null | undefined) => void }) {
  const { run } = props;
  if (run.status === "idle") return null;
  const where = run.active ? `${run.active.routine} / ${run.active.node}` : "";
  let text: string;
  let cls = run.status;
  let target: { routine?: string | null; node?: string | null } | null = null;
  switch (run.status) {
    case "starting":
      text = "Starting the run…";
      break;
    case "running":
    case "paused":
      text = `${run.status === "running" ? "Running" : "Paused"}${where ? ` at ${where}` : ""} · ${run.t.toFixed(1)} s · ${run.trace.length} steps`;
      if (run.active) target = run.active;
      break;
    case "finished":
      text = `Finished in ${run.t.toFixed(1)} s · ${run.trace.length} steps`;
      break;
    case "stopped":
      text = `Stopped after ${run.t.toFixed(1)} s`;
      break;
    case "failed": {
      const e = run.error;
      text = `Failed${e?.node ? ` at ${e.routine} / ${e.node}` : ""}: ${e?.message ?? "unknown error"}${e?.code ? ` (${e.code})` : ""}`;
      if (e?.node) target = e;
      cls = "failed";
      break;
    }
    default:
      text = run.status;
  }
  return (
    <div
      className={`run-banner run-${cls} ${target ? "clickable" : ""}`}
      data-testid="run-banner"
      title={target ? "Show this node" : undefined}
      onClick={() => target && props.onFocus(target.routine, target.node)}
    >
      <span className="run-dot" />
      {text}
    </div>
  );
}
