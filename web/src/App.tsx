// The KiloBot IDE: wires the program and run state, the live connections and the panels.
import { useCallback, useEffect, useMemo, useReducer, useRef, useState } from "react";
import { api, ApiError } from "./api";
import type { Diagnostic, ParamEditedMessage, Program, RunRecord, RunSummary } from "./generated/api";
import { freshId } from "./graph";
import { diffPrograms } from "./programDiff";
import { useCanvasView } from "./hooks/useCanvasView";
import { useCompile } from "./hooks/useCompile";
import { useDebugSession } from "./hooks/useDebugSession";
import { usePanelSizes } from "./hooks/usePanelSizes";
import { useReplay } from "./hooks/useReplay";
import { useRunStream } from "./hooks/useRunStream";
import { sceneSelection, targetOf, useSceneLink } from "./hooks/useSceneLink";
import { useServerLists } from "./hooks/useServerLists";
import { useShortcuts } from "./hooks/useShortcuts";
import { useSnippets } from "./hooks/useSnippets";
import { estimatedSize, layoutRoutine, needsLayout, type SizeOf } from "./layout";
import { poseKindOf } from "./ParamForm";
import { BottomPanel, type BottomTab } from "./panels/BottomPanel";
import { Canvas } from "./panels/Canvas";
import { ConflictDialog, type Conflict } from "./panels/ConflictDialog";
import { DebugPanel } from "./panels/DebugPanel";
import { HistoryPanel } from "./panels/HistoryPanel";
import { NewDialog, type NewChoice } from "./panels/NewDialog";
import { Palette } from "./panels/Palette";
import { ParamsPanel } from "./panels/ParamsPanel";
import { ReplayPanel } from "./panels/ReplayPanel";
import { RoutineTabs } from "./panels/RoutineTabs";
import { Splitter } from "./panels/Splitter";
import { Toolbar, type RunOptions } from "./panels/Toolbar";
import { ValidatePanel, type OpenedRun } from "./panels/ValidatePanel";
import { Viewer3D } from "./panels/Viewer3D";
import { nodeKey } from "./state/debug";
import { clone, initialProgram, isDirty, newRoutine, pieceIds, programReducer, withParams, withPiece, withRoutine, withWire, withoutNodes } from "./state/program";
import { failureFocus, hasEnded, idleRun, isGoing, runReducer, type RunFailure, type RunMessage, type RunStatus } from "./state/run";
import { editorProgram, emptyProgram, type Json, type NodeTypeInfo, type ProgramDoc, type ProgramEdge, type ProgramNode } from "./types";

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

/** The run going on the server on `cell`, if any: one of program `name` first. */
function goingRunOn(runs: RunSummary[], cell: string, name: string): RunSummary | undefined {
  const going = runs.filter((r) => r.cell === cell && isGoing(r.status as RunStatus));
  return going.find((r) => r.program === name) ?? going[0];
}

export default function App() {
  const flowRef = useRef<HTMLDivElement | null>(null);
  const view = useCanvasView(flowRef);
  const { rf, showRoutine, showSoon } = view;
  const [protocolError, setProtocolError] = useState<string | null>(null);
  const { catalog, catalogError, cells, scenes, scenesLoaded, programs, programsError, refreshPrograms } = useServerLists(setProtocolError);
  const [edits, dispatch] = useReducer(programReducer, undefined, () => initialProgram(emptyProgram("untitled", "ur5_bin")));
  const program = edits.doc;
  const dirty = isDirty(edits);
  const [stored, setStored] = useState<{ name: string | null; revision: number }>({ name: null, revision: 0 });
  const [nameInput, setNameInput] = useState("untitled");
  const [activeRoutine, setActiveRoutine] = useState("main");
  const [selected, setSelected] = useState<Set<string>>(new Set());
  const { diagnostics, state: compileState } = useCompile(program);
  const [options, setOptions] = useState<RunOptions>({ scene: "", preplan: true, speed: 1, seed: 0 });
  const [validating, setValidating] = useState(false);
  /** The failure of a campaign run opened from the Validate panel, shown as a problem at its node. */
  const [campaignProblem, setCampaignProblem] = useState<Diagnostic | null>(null);
  const shownDiagnostics = useMemo(() => (campaignProblem ? [...diagnostics, campaignProblem] : diagnostics), [diagnostics, campaignProblem]);
  const [follow, setFollow] = useState(true);
  const [run, runDispatch] = useReducer(runReducer, undefined, idleRun);
  const [bottomTab, setBottomTab] = useState<BottomTab>("problems");
  const [message, setMessage] = useState<{ kind: "info" | "error"; text: string } | null>(null);
  /** A save refused because the program was saved elsewhere: the two versions, to choose from. */
  const [conflict, setConflict] = useState<Conflict | null>(null);
  const [historyShown, setHistoryShown] = useState(false);
  /** The program as the shown run started from it: once edited, the run's marks are of an earlier version. */
  const [ranDoc, setRanDoc] = useState<ProgramDoc | null>(null);
  const [show3d, setShow3d] = useState(() => new URLSearchParams(window.location.search).get("view3d") !== "0");
  const [big3d, setBig3d] = useState(false);
  const [replaying, setReplaying] = useState(false);
  const replay = useReplay({ view3d: show3d, onError: useCallback((text: string) => setMessage({ kind: "error", text }), []) });
  /** What the canvas, variables and timeline show: the replay's moment while there is a replay, else the live run. */
  const shownRun = replay.state ?? run;
  const panels = usePanelSizes();
  const { sizes } = panels;
  const sideRef = useRef<HTMLElement | null>(null);
  const clipboard = useRef<{ nodes: ProgramNode[]; edges: ProgramEdge[] } | null>(null);
  const programRef = useRef(program);
  programRef.current = program;
  /** The editor's first document: the program asked for at start-up replaces only this one. */
  const firstDoc = useRef(program);
  /** The program's name was typed by the user (then the start-up program leaves it). */
  const nameTyped = useRef(false);

  const typeInfo = useMemo(() => new Map((catalog?.node_types ?? []).map((t) => [t.type, t])), [catalog]);
  const typeInfoRef = useRef(typeInfo);
  typeInfoRef.current = typeInfo;
  const routine = program.routines.find((r) => r.name === activeRoutine) ?? program.routines[0];
  const routineName = routine?.name ?? activeRoutine;

  // ------------------------------------------------------------------ program edits (undoable)
  const edit = useCallback((update: (doc: ProgramDoc) => ProgramDoc, group?: string) => dispatch({ type: "edit", update, group }), []);
  const endGesture = useCallback(() => dispatch({ type: "end_group" }), []);
  const undo = useCallback(() => dispatch({ type: "undo" }), []);
  const redo = useCallback(() => dispatch({ type: "redo" }), []);
  useEffect(() => {
    // A press anywhere starts a new gesture: edits before it are one undo step, those after another.
    window.addEventListener("pointerdown", endGesture, true);
    return () => window.removeEventListener("pointerdown", endGesture, true);
  }, [endGesture]);

  /** Whether unsaved edits may go (asks when there are some). */
  const mayDiscard = useCallback(
    () => !dirty || window.confirm(`Discard the unsaved changes to ${nameInput || "this program"}?`),
    [dirty, nameInput],
  );
  useEffect(() => {
    if (!dirty) return;
    const warn = (e: BeforeUnloadEvent) => {
      e.preventDefault();
      e.returnValue = "";
    };
    window.addEventListener("beforeunload", warn);
    return () => window.removeEventListener("beforeunload", warn);
  }, [dirty]);

  const loadDocument = useCallback(
    (doc: ProgramDoc, name: string | null, rev: number, saved = true) => {
      dispatch({ type: "load", doc, saved });
      setStored({ name, revision: rev });
      setNameInput(name ?? doc.name ?? "untitled");
      setSelected(new Set());
      setActiveRoutine(doc.routines.find((r) => r.name === "main") ? "main" : doc.routines[0]?.name ?? "main");
      setConflict(null);
      setCampaignProblem(null);
      showSoon();
      if (doc.routines.some((r) => needsLayout(r.nodes))) {
        // Nodes without positions (a program written by hand or by a tool) are laid out on open.
        withLayout(doc, typeInfoRef.current)
          .then((laid) => {
            dispatch({ type: "settle", from: doc, doc: laid });
            showSoon();
          })
          .catch(() => undefined);
      }
    },
    [showSoon],
  );

  // ------------------------------------------------------------------ start-up
  // The program asked for in the address (?program=), else the server's default, opens first.
  const opened = useRef(false);
  useEffect(() => {
    if (!programs || opened.current) return;
    opened.current = true;
    const wanted = new URLSearchParams(window.location.search).get("program");
    const names = programs.programs.map((p) => p.name);
    const pick = wanted && names.includes(wanted) ? wanted : programs.default ?? names[0];
    if (!pick) return;
    api
      .program(pick)
      .then((s) => {
        // Someone who has already begun (New, Import, an edit, a name typed) keeps their work.
        if (programRef.current !== firstDoc.current || nameTyped.current) return;
        loadDocument(editorProgram(s.program), s.name, s.revision);
      })
      .catch((e: Error) => setMessage({ kind: "error", text: `cannot open ${pick}: ${e.message}` }));
  }, [programs, loadDocument]);
  useEffect(() => {
    if (programsError) setMessage({ kind: "error", text: `cannot list programs: ${programsError}` });
  }, [programsError]);

  useEffect(() => {
    // Cards grow once the catalog names their ports: show the routine again.
    if (catalog) showSoon();
  }, [catalog, showSoon]);

  // ------------------------------------------------------------------ runs
  /** The program has been changed (beyond moving cards) since the shown run started. */
  const runOfEarlierVersion = useMemo(
    () => !!ranDoc && ranDoc !== program && diffPrograms(ranDoc, program).some((d) => d.kind !== "position"),
    [ranDoc, program],
  );
  const startingRef = useRef(false);
  const onBatch = useCallback(
    (batch: RunMessage[]) => {
      const ended = batch.find((e) => e.type === "run_ended" && e.status === "failed");
      if (ended) setBottomTab("problems");
      if (!follow) return;
      // A failure is shown where it happened: inside the plan-routine when it is known there.
      const failed = ended?.type === "run_ended" && ended.error ? failureFocus({ ...(ended.error as RunFailure), inside: ended.inside }) : null;
      const last = failed ?? [...batch].reverse().find((e) => e.type === "node_entered");
      if (!last || !last.routine || !last.node) return;
      const r = last.routine;
      setActiveRoutine((cur) => (programRef.current.routines.some((x) => x.name === r) ? r : cur));
      // Keep the running node in sight: pan (at the same zoom) when it is off screen.
      const n = programRef.current.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === last.node);
      if (n?.position) view.keepInSight(n.position[0], n.position[1]);
    },
    [follow, view],
  );
  useRunStream(run.id, runDispatch, { onBatch, onRefused: setProtocolError });
  const debug = useDebugSession(stored.name ?? nameInput, program, run, useCallback((text: string) => setMessage({ kind: "error", text }), []));

  /** Show a going run of the open program: canvas highlight, trace, variables, timeline, 3D. */
  const attachTo = useCallback((info: RunSummary) => {
    runDispatch({ type: "attach", info });
    setRanDoc(programRef.current);
    setBottomTab("trace");
  }, []);

  // After a reload mid-run: the run of this program still going on the server is shown again.
  useEffect(() => {
    const name = stored.name;
    if (!name) return;
    let cancelled = false;
    api
      .runs()
      .then((l) => {
        const going = goingRunOn(l.runs, programRef.current.cell, name);
        if (cancelled || !going || going.program !== name || startingRef.current) return;
        attachTo(going);
      })
      .catch(() => undefined);
    return () => {
      cancelled = true;
    };
  }, [stored.name, attachTo]);

  const startRun = async () => {
    if (isGoing(run.status) || startingRef.current) return;
    const name = nameInput;
    startingRef.current = true;
    setCampaignProblem(null);
    runDispatch({ type: "starting" });
    setRanDoc(programRef.current);
    setBottomTab("trace");
    try {
      // One run at a time on a simulated cell: one going already (another tab, a reload) is
      // shown instead of starting a second.
      const cell = programRef.current.cell;
      // The run this page saw end may still be listed as going for a moment: it is not "going".
      const ended = hasEnded(run.status) ? run.id : null;
      const going = goingRunOn((await api.runs()).runs.filter((r) => r.run_id !== ended), cell, name);
      if (going?.program === name) {
        runDispatch({ type: "attach", info: going });
        setMessage({ kind: "info", text: `${name} is running already on cell ${cell} (run ${going.run_id}): showing that run` });
        return;
      }
      if (going) throw new Error(`cell ${cell} is busy: ${going.program} is running on it (run ${going.run_id}); stop that run first`);
      const info = await api.startRun({ program: { ...programRef.current, name }, scene: options.scene || null, preplan: options.preplan, speed: options.speed, seed: options.seed, faults: debug.faults, breakpoints: debug.runBreakpoints });
      runDispatch({ type: "started", id: info.run_id });
    } catch (e) {
      const err = e as ApiError;
      runDispatch({ type: "start_failed", message: err.message });
      setMessage({ kind: "error", text: `run not started: ${err.message}` });
      setBottomTab("problems");
    } finally {
      startingRef.current = false;
    }
  };
  const control = async (a: "stop" | "pause" | "resume" | "step") => {
    if (!run.id) return;
    try {
      const info = await api.control(run.id, a);
      runDispatch({ type: "control", status: info.status });
    } catch (e) {
      setMessage({ kind: "error", text: (e as Error).message });
    }
  };

  // ------------------------------------------------------------------ canvas edits
  const addNode = useCallback(
    (type: string, at?: { x: number; y: number }, from?: { node: string; port: string }) => {
      const r = programRef.current.routines.find((x) => x.name === routineName);
      if (!r) return;
      const id = freshId(type, new Set(r.nodes.map((n) => n.id)));
      const pos = at ?? rf.screenToFlowPosition({ x: window.innerWidth / 2, y: window.innerHeight / 2 });
      const label = typeInfo.get(type)?.title;
      edit((doc) => {
        const added = withRoutine(doc, routineName, (rr) => void rr.nodes.push({ id, type, params: {}, position: [Math.round(pos.x), Math.round(pos.y)], label }));
        return from ? withWire(added, routineName, from.node, from.port, id) : added;
      });
      setSelected(new Set([id]));
    },
    [edit, rf, typeInfo, routineName],
  );

  /** Lay out the open routine (undoable), with the cards' measured sizes. */
  const layoutActive = useCallback(async () => {
    const doc = programRef.current;
    const r = doc.routines.find((x) => x.name === routineName);
    if (!r) return;
    const sizes = new Map(rf.getNodes().map((n) => [n.id, n.measured]));
    const sizeOf: SizeOf = (n, ports) => {
      const m = sizes.get(n.id);
      return m?.width && m.height ? { width: m.width, height: m.height } : estimatedSize(n, ports);
    };
    const pos = await layoutRoutine(doc, r, typeInfo, sizeOf);
    edit((d) => withRoutine(d, r.name, (rr) => rr.nodes.forEach((n) => (n.position = pos.get(n.id) ?? n.position))));
    showSoon();
  }, [routineName, typeInfo, rf, edit, showSoon]);

  const copy = useCallback(() => {
    if (!routine) return;
    const nodes = routine.nodes.filter((n) => selected.has(n.id));
    const ids = new Set(nodes.map((n) => n.id));
    clipboard.current = { nodes: clone(nodes), edges: clone(routine.edges.filter((e) => ids.has(e.from) && ids.has(e.to))) };
  }, [routine, selected]);

  const paste = useCallback(() => {
    const cb = clipboard.current;
    const r = programRef.current.routines.find((x) => x.name === routineName);
    if (!cb || cb.nodes.length === 0 || !r) return;
    const ids = pieceIds(r, cb);
    edit((doc) => withPiece(doc, routineName, cb, ids, 40, 40));
    setSelected(new Set(ids.values()));
  }, [edit, routineName]);

  const snippetError = useCallback((text: string) => setMessage({ kind: "error", text }), []);
  const snippets = useSnippets(snippetError);
  /** Save the selected nodes of the open routine (and the edges between them) as snippet `name`. */
  const saveSnippet = useCallback(
    async (name: string, description: string) => {
      const r = programRef.current.routines.find((x) => x.name === routineName);
      if (!r) return;
      const nodes = r.nodes.filter((n) => selected.has(n.id));
      const edges = r.edges.filter((e) => selected.has(e.from) && selected.has(e.to));
      await snippets.save(name, { description, nodes, edges });
    },
    [routineName, selected, snippets],
  );

  /** Insert a saved snippet with its top-left node at `at` (flow coordinates; default: the view's middle). */
  const insertSnippet = useCallback(
    async (name: string, at?: { x: number; y: number }) => {
      try {
        const piece = await api.snippet(name);
        const r = programRef.current.routines.find((x) => x.name === routineName);
        if (!r) return;
        const ids = pieceIds(r, piece);
        const p = at ?? rf.screenToFlowPosition({ x: window.innerWidth / 2, y: window.innerHeight / 2 });
        const x0 = Math.min(...piece.nodes.map((n) => n.position?.[0] ?? 0));
        const y0 = Math.min(...piece.nodes.map((n) => n.position?.[1] ?? 0));
        edit((doc) => withPiece(doc, routineName, piece, ids, p.x - x0, p.y - y0));
        setSelected(new Set(ids.values()));
      } catch (e) {
        setMessage({ kind: "error", text: `snippet ${name}: ${(e as Error).message}` });
      }
    },
    [edit, routineName, rf],
  );

  const deleteSelected = useCallback(() => {
    const ids = [...selected];
    if (!ids.length) return;
    edit((doc) => withoutNodes(doc, routineName, ids));
    setSelected(new Set());
  }, [selected, edit, routineName]);

  // ------------------------------------------------------------------ save / load
  const save = useCallback(
    async (overwriteRevision?: number) => {
      const name = nameInput.trim();
      const rev = overwriteRevision ?? (name === stored.name ? stored.revision : 0);
      const doc = programRef.current;
      try {
        const s = await api.save(name, { ...doc, name }, rev);
        dispatch({ type: "saved", doc });
        setStored({ name: s.name, revision: s.revision });
        setConflict(null);
        setMessage({ kind: "info", text: `saved ${s.name} (revision ${s.revision})` });
        refreshPrograms();
      } catch (e) {
        const err = e as ApiError;
        setMessage({ kind: "error", text: `not saved: ${err.message}` });
        if (err.status === 409) {
          // Saved elsewhere: show what differs between theirs and mine, to choose from.
          const d = err.detail as { current_revision?: number };
          const current = d?.current_revision ?? 0;
          const theirs = current ? await api.program(name).then((t) => editorProgram(t.program), () => null) : null;
          setConflict({ name, base: rev, current: theirs ? current : 0, theirs, mine: doc });
        }
      }
    },
    [nameInput, stored, refreshPrograms],
  );

  /** Open a stored program (asks before unsaved edits go); whether it was opened. */
  const openProgram = useCallback(
    async (name: string, force = false): Promise<boolean> => {
      if (!force && !mayDiscard()) return false;
      try {
        const s = await api.program(name);
        loadDocument(editorProgram(s.program), s.name, s.revision);
        return true;
      } catch (e) {
        setMessage({ kind: "error", text: (e as Error).message });
        return false;
      }
    },
    [mayDiscard, loadDocument],
  );

  /** New: asks before unsaved edits go, then offers an empty program and the templates. */
  const [newShown, setNewShown] = useState(false);
  const newProgram = () => {
    if (mayDiscard()) setNewShown(true);
  };
  const chooseNew = (c: NewChoice) => {
    setNewShown(false);
    if (c.kind === "empty") {
      loadDocument(emptyProgram("untitled", c.cell), null, 0);
      return;
    }
    // A template opens as a new program, under a name no stored program has, ready to run on its cell.
    const taken = new Set((programs?.programs ?? []).map((p) => p.name));
    let name = c.template.name;
    for (let k = 2; taken.has(name); k++) name = `${c.template.name}_${k}`;
    loadDocument(editorProgram({ ...c.program, name }), null, 0);
    setOptions((o) => ({ ...o, scene: "" }));
    setMessage({ kind: "info", text: `${c.template.title} opened as ${name}: Run runs it on cell ${c.template.cell}${c.template.scene ? ` with scene ${c.template.scene}` : ""}; save it to keep it` });
  };
  const exportProgram = () => {
    const blob = new Blob([JSON.stringify({ ...program, name: nameInput }, null, 2)], { type: "application/json" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `${nameInput || "program"}.json`;
    a.click();
    URL.revokeObjectURL(a.href);
  };
  const importProgram = (f: File) => {
    if (!mayDiscard()) return;
    f.text().then((t) => {
      try {
        const file = JSON.parse(t) as Program;
        if (!file || typeof file !== "object" || !Array.isArray(file.routines)) throw new Error("not a KiloBot program (no routines)");
        loadDocument(editorProgram(file), null, 0, false);
        setNameInput(file.name || f.name.replace(/\.json$/, ""));
        setMessage({ kind: "info", text: `imported ${f.name}; save it to keep it` });
      } catch (e) {
        setMessage({ kind: "error", text: `cannot import ${f.name}: ${(e as Error).message}` });
      }
    });
  };

  useShortcuts({
    save: () => void save(),
    undo,
    redo,
    copy,
    paste,
    selectAll: () => setSelected(new Set(routine?.nodes.map((n) => n.id) ?? [])),
    fit: showRoutine,
    layout: () => void layoutActive(),
    breakpoint: () => selected.size === 1 && debug.toggleBreakpoint(nodeKey(routineName, [...selected][0])),
  });

  // ------------------------------------------------------------------ routines
  const addRoutine = (name: string, kind: "routine" | "plan"): boolean => {
    if (!/^[A-Za-z_][A-Za-z0-9_]*$/.test(name) || program.routines.some((r) => r.name === name)) {
      setMessage({ kind: "error", text: `routine name ${JSON.stringify(name)} is empty, invalid or taken` });
      return false;
    }
    edit((doc) => ({ ...doc, routines: [...doc.routines, newRoutine(name, kind)] }));
    setActiveRoutine(name);
    return true;
  };
  const removeRoutine = (name: string) => {
    if (name === "main" || !window.confirm(`Delete routine ${name}?`)) return;
    edit((doc) => ({ ...doc, routines: doc.routines.filter((r) => r.name !== name) }));
    setActiveRoutine("main");
  };
  const openRoutine = (name: string) => {
    setActiveRoutine(name);
    setSelected(new Set());
    showSoon();
  };

  // ------------------------------------------------------------------ selection, params, 3D
  const selNode = selected.size === 1 && routine ? routine.nodes.find((n) => selected.has(n.id)) : undefined;
  const selInfo = selNode ? typeInfo.get(selNode.type) : undefined;

  const cellInfo = cells.find((c) => c.name === program.cell);
  const choices = useMemo(
    () => ({
      routines: program.routines.filter((r) => r.name !== routineName).map((r) => r.name),
      services: ["camera", "robot", ...(cellInfo?.devices ?? [])],
      variables: Object.keys(program.variables ?? {}),
      object_types: [...new Set(scenes.filter((s) => s.cells?.includes(program.cell)).flatMap((s) => s.object_types ?? []))],
      frames: cellInfo?.frames ?? ["world"],
    }),
    [program.routines, program.variables, routineName, cellInfo, scenes, program.cell],
  );
  const selection = useMemo(() => sceneSelection(program, routine, selNode, typeInfo), [program, routine, selNode, typeInfo]);
  const scene = useSceneLink({
    shown: show3d,
    selection,
    onParamEdited: useCallback(
      (msg: ParamEditedMessage) => {
        const doc = programRef.current;
        const r = doc.routines.find((x) => x.name === msg.routine) ?? doc.routines.find((x) => x.nodes.some((n) => n.id === msg.node));
        const n = r?.nodes.find((x) => x.id === msg.node);
        // The updates of one gizmo drag are one undo step (a press in the 3D view starts the next).
        // A target given by a variable: the variable's value is what the run uses, so it is edited.
        const v = msg.variable;
        if (v) edit((d) => ({ ...d, variables: { ...(d.variables ?? {}), [v]: msg.value as Json } }), `gizmo:variables/${v}`);
        else if (r && n) edit((d) => withParams(d, r.name, n.id, { ...(n.params ?? {}), [msg.param]: msg.value }), `gizmo:${r.name}/${n.id}/${msg.param}`);
      },
      [edit],
    ),
    onRefused: setProtocolError,
  });

  /** The robot's IK answer for a pose of the selected node (an object target by its grasp, an offset from its base). */
  const reach = useCallback(
    (path: string[], value: Json) => {
      const object = !!selInfo && poseKindOf(selInfo.params_schema, path[0]) === "object";
      const relative = selection.param === path[0] ? selection.relative : null;
      return api.reach({ cell: program.cell, value, target: object ? "object" : "tcp", object_type: object && path.length > 1 ? path[path.length - 1] : null, scene: options.scene || null, relative });
    },
    [selInfo, selection, program.cell, options.scene],
  );

  const teach = async (kind: "pose" | "joints", path: string[]) => {
    if (!selNode) return;
    try {
      // A target given by a variable is taught into that variable (the value the run uses).
      const target = targetOf(program, selNode, selInfo);
      const viaVar = target?.variable && path[0] === target.param ? target.variable : null;
      const params = clone(viaVar ? { [path[0]]: target?.value ?? null } : (selNode.params ?? {})) as Record<string, Json>;
      let cur: Record<string, Json> = params;
      for (const k of path.slice(0, -1)) {
        if (!cur[k] || typeof cur[k] !== "object") cur[k] = {};
        cur = cur[k] as Record<string, Json>;
      }
      // A pose given in a frame of the cell is taught in that frame.
      const old = cur[path[path.length - 1]];
      const frame = old && typeof old === "object" && !Array.isArray(old) && typeof old.frame === "string" ? old.frame : undefined;
      // An object target takes the object's pose (held, or the TCP with the grasp undone), never the tool's.
      const objectTarget = kind === "pose" && selInfo !== undefined && poseKindOf(selInfo.params_schema, path[0]) === "object";
      const objectType = objectTarget && path.length > 1 ? path[path.length - 1] : undefined;
      // Read from the server at the moment of the click: the going run's robot, else home.
      const j = await api.teach({ cell: program.cell, frame, objectType, scene: options.scene || undefined });
      const taught = objectTarget ? j.object_pose : kind === "pose" ? j.tcp_pose : j.positions;
      if (!taught) throw new Error(j.object_from);
      cur[path[path.length - 1]] = taught as Json;
      const id = selNode.id;
      if (viaVar) edit((doc) => ({ ...doc, variables: { ...(doc.variables ?? {}), [viaVar]: params[path[0]] } }));
      else edit((doc) => withParams(doc, routineName, id, params));
      const from = j.source === "run" ? "the robot of the going run" : "the robot at home (no run goes)";
      const what = viaVar ? `variable ${viaVar} (the target the run uses)` : path.join(".");
      setMessage({ kind: "info", text: `taught ${what} from ${from}${objectTarget ? `: ${j.object_from}` : ""}` });
    } catch (e) {
      setMessage({ kind: "error", text: `teach failed: ${(e as Error).message}` });
    }
  };

  const focusNode = useCallback(
    (name: string | null | undefined, nodeId: string | null | undefined) => {
      if (name && programRef.current.routines.some((r) => r.name === name)) setActiveRoutine(name);
      if (!nodeId) return;
      setSelected(new Set([nodeId]));
      setTimeout(() => {
        const r = programRef.current.routines.find((x) => x.name === (name ?? routineName));
        const n = r?.nodes.find((x) => x.id === nodeId);
        if (n?.position) view.centreOn(n.position[0], n.position[1]);
      }, 30);
    },
    [view, routineName],
  );

  // ------------------------------------------------------------------ replay
  /** A node as people read it: its label (else its id), as the open program names it. */
  const labelOf = useCallback((r: string, id: string) => {
    const n = program.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === id);
    return n?.label ? `${n.label} (${r})` : `${r}/${id}`;
  }, [program]);
  /** The program a replayed record ran, in the editor (unsaved, like an import). */
  /** Show a going run in the editor: attach to it, its program opened first when another is. */
  const showRun = async (r: RunSummary) => {
    replay.close();
    if (r.program === (stored.name ?? nameInput) && r.cell === programRef.current.cell) {
      attachTo(r);
      return;
    }
    // The program opened by name: the editor then attaches to its going run (as after a reload).
    if (!programs?.programs.some((p) => p.name === r.program)) {
      setMessage({ kind: "error", text: `run ${r.run_id} runs program ${r.program}, which is not stored in the workspace: it cannot be shown in the editor` });
      return;
    }
    await openProgram(r.program);
  };
  const openRecordProgram = (record: RunRecord) => {
    if (!record.program || !mayDiscard()) return;
    loadDocument(editorProgram(record.program as unknown as Program), null, 0, false);
    setNameInput(record.program_name);
    setMessage({ kind: "info", text: `opened the program of run ${record.run_id}; save it to keep it` });
  };
  // A run started (or attached to) ends the replay: the canvas shows the live run again.
  const closeReplay = replay.close;
  useEffect(() => {
    if (run.id) closeReplay();
  }, [run.id, closeReplay]);
  // The replayed node stays in sight, as the running node does.
  const replayActive = replay.state?.active;
  useEffect(() => {
    if (!follow || !replayActive) return;
    const { routine: r, node } = replayActive;
    setActiveRoutine((cur) => (programRef.current.routines.some((x) => x.name === r) ? r : cur));
    const n = programRef.current.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === node);
    if (n?.position) view.keepInSight(n.position[0], n.position[1]);
  }, [follow, replayActive, view]);

  /** A failed campaign run in the editor: its program, its scene and seed for the next Run, its failing node. */
  const [pendingFocus, setPendingFocus] = useState<{ routine: string | null; node: string | null } | null>(null);
  const openCampaignRun = async (r: OpenedRun) => {
    if (!(await openProgram(r.program))) return;
    setOptions((o) => ({ ...o, scene: r.scene ?? "", seed: r.seed, preplan: r.preplan }));
    setCampaignProblem({ severity: "error", code: r.code, routine: r.routine, node: r.node, port: null, message: `campaign ${r.campaignId} run ${r.index} (scene ${r.scene ?? "default"}, seed ${r.seed}) failed here: ${r.message}` });
    setBottomTab("problems");
    setMessage({ kind: "info", text: `opened run ${r.index} of campaign ${r.campaignId}: press Run to replay it` });
    setPendingFocus({ routine: r.routine, node: r.node });
  };
  // The failing node is shown once the run's program is in the editor.
  useEffect(() => {
    if (!pendingFocus || !program.routines.some((x) => x.name === pendingFocus.routine)) return;
    setPendingFocus(null);
    focusNode(pendingFocus.routine, pendingFocus.node);
  }, [pendingFocus, program, focusNode]);

  return (
    <div className="app" style={{ "--side-w": `${sizes.side}px`, "--bottom-h": `${sizes.bottom}px` } as React.CSSProperties}>
      <Toolbar
        programs={programs?.programs ?? []}
        storedName={stored.name}
        name={nameInput}
        revision={stored.revision}
        dirty={dirty}
        undoSteps={edits.past.length}
        redoSteps={edits.future.length}
        cell={program.cell}
        scenes={scenes}
        scenesLoaded={scenesLoaded}
        options={options}
        run={run}
        onOptions={setOptions}
        onName={(name: string) => {
          nameTyped.current = true;
          setNameInput(name);
        }}
        onOpen={(n) => void openProgram(n)}
        onSave={() => void save()}
        onNew={newProgram}
        onImport={importProgram}
        onExport={exportProgram}
        onUndo={undo}
        onRedo={redo}
        onCopy={copy}
        onPaste={paste}
        onDelete={deleteSelected}
        onFit={showRoutine}
        onLayout={() => void layoutActive()}
        onRun={() => void startRun()}
        onControl={(a) => void control(a)}
        replaying={replaying}
        onReplay={() => {
          if (replaying) replay.close();
          setReplaying(!replaying);
        }}
        validating={validating}
        onValidate={() => {
          setValidating((v) => !v);
          setHistoryShown(false);
        }}
        historyShown={historyShown}
        onHistory={() => {
          setHistoryShown((v) => !v);
          setValidating(false);
        }}
      />
      <ReplayPanel
        shown={replaying}
        onClose={() => {
          setReplaying(false);
          replay.close();
        }}
        controls={replay}
        refresh={run.status}
        programName={nameInput}
        labelOf={labelOf}
        onOpenProgram={openRecordProgram}
        onShowRun={(r) => void showRun(r)}
      />
      <ValidatePanel
        shown={validating}
        program={stored.name}
        cell={program.cell}
        dirty={dirty}
        scenes={scenes}
        onClose={() => setValidating(false)}
        onOpenRun={(r) => void openCampaignRun(r)}
        onRefused={setProtocolError}
      />
      <HistoryPanel
        shown={historyShown}
        name={stored.name}
        revision={stored.revision}
        doc={program}
        dirty={dirty}
        onRestored={(s) => loadDocument(editorProgram(s.program), s.name, s.revision)}
        onClose={() => setHistoryShown(false)}
        onMessage={(kind, text) => setMessage({ kind, text })}
      />
      {newShown && <NewDialog cell={program.cell} cells={cells} onChoose={chooseNew} onCancel={() => setNewShown(false)} />}
      {conflict && (
        <ConflictDialog
          conflict={conflict}
          onKeepMine={() => void save(conflict.current)}
          onTakeTheirs={() => void openProgram(conflict.name, true)}
          onCancel={() => setConflict(null)}
        />
      )}
      {protocolError ? (
        <div className="message error protocol" data-testid="protocol-banner" role="alert">{protocolError}</div>
      ) : message && (
        <div className={`message ${message.kind}`} data-testid="message" onClick={() => setMessage(null)}>
          {message.text}
        </div>
      )}
      <Palette
        catalog={catalog}
        catalogError={catalogError}
        routine={routine}
        onAdd={(t) => addNode(t)}
        snippets={snippets.snippets}
        onAddSnippet={(n) => void insertSnippet(n)}
        onDeleteSnippet={(n) => snippets.remove(n).catch((e: Error) => setMessage({ kind: "error", text: `snippet ${n}: ${e.message}` }))}
      />
      <main className="canvas">
        <RoutineTabs
          program={program}
          active={routine?.name}
          diagnostics={diagnostics}
          follow={follow}
          failedRoutine={run.status === "failed" ? failureFocus(run.error)?.routine : null}
          onFollow={setFollow}
          onOpen={openRoutine}
          onAdd={addRoutine}
          onRemove={removeRoutine}
        />
        <Canvas
          flowRef={flowRef}
          program={program}
          routine={routine}
          typeInfo={typeInfo}
          catalogLoaded={!!catalog}
          selected={selected}
          diagnostics={shownDiagnostics}
          run={shownRun}
          runOfEarlierVersion={runOfEarlierVersion}
          breakpoints={debug.breakpoints}
          onBreakpoint={debug.toggleBreakpoint}
          coverage={debug.coverage}
          onSelect={setSelected}
          onEdit={edit}
          onGestureEnd={endGesture}
          onDropType={(t, at, from) => addNode(t, rf.screenToFlowPosition(at), from)}
          onDropSnippet={(n, at) => void insertSnippet(n, rf.screenToFlowPosition(at))}
          onSaveSnippet={saveSnippet}
          onFocus={focusNode}
        />
      </main>
      <Splitter dir="col" testid="split-side" onStart={panels.start} onMove={(d) => panels.move((at) => ({ side: Math.min(900, Math.max(280, at.side - d)) }))} />
      <Splitter dir="row" testid="split-bottom" onStart={panels.start} onMove={(d) => panels.move((at) => ({ bottom: Math.min(window.innerHeight - 200, Math.max(80, at.bottom - d)) }))} />
      <aside className="side" ref={sideRef} style={{ "--viewer-h": `${Math.round(sizes.viewer * 100)}%` } as React.CSSProperties}>
        <ParamsPanel
          program={program}
          routine={routineName}
          node={selNode}
          info={selInfo}
          cells={cells}
          selectedCount={selected.size}
          choices={choices}
          onEdit={edit}
          onGestureEnd={endGesture}
          onTeach={(k, p) => void teach(k, p)}
          onFocusPose={(p, k) => {
            // Edit in 3D on an unset target: it starts where the robot is (the TCP, or the object it would hold).
            const t = targetOf(program, selNode, selInfo);
            if (t && p[0] === t.param && (t.value === null || t.value === undefined)) void teach(k, p);
            setShow3d(true);
          }}
          selection={selection}
          reach={reach}
        />
        <DebugPanel program={program} typeInfo={typeInfo} services={choices.services} debug={debug} run={run} onFocus={focusNode} />
        {show3d && !big3d && (
          <Splitter
            dir="row"
            testid="split-viewer"
            onStart={panels.start}
            onMove={(d) => {
              const h = sideRef.current?.clientHeight ?? 800;
              panels.move((at) => ({ viewer: Math.min(0.85, Math.max(0.2, at.viewer - d / h)) }));
            }}
          />
        )}
        <Viewer3D shown={show3d} big={big3d} connected={scene.connected} onShow={setShow3d} onBig={setBig3d} onPress={endGesture} />
      </aside>
      <BottomPanel tab={bottomTab} onTab={setBottomTab} diagnostics={shownDiagnostics} compileState={compileState} run={shownRun} replayAt={replay.replay ? { t: replay.t, duration: replay.replay.duration } : null} onFocus={focusNode} />
    </div>
  );
}
