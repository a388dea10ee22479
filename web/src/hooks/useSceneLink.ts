// The link to the 3D view: the selected target parameter is shown there (its gizmo), and the
// gizmo's moves come back as edits of that parameter.
import { useEffect, useRef, useState } from "react";
import { api, checkProtocol, wsUrl } from "../api";
import type { BaseStep, ParamEditedMessage, SelectRequest, ServerMessage } from "../generated/api";
import { hintOf, targetParams } from "../ParamForm";
import type { EditorRoutine, Json, NodeTypeInfo, ProgramDoc, ProgramNode } from "../types";

/** Where the value of a target parameter lives: the node's parameter, or — when the node names
 * a variable that replaces it (`x-replaces`, e.g. `target_var`) — that variable's initial value,
 * which is what the run uses. */
export interface TargetValue {
  param: string;
  kind: "pose" | "joints";
  /** The variable the run takes the target from, if any. */
  variable: string | null;
  value: Json;
}

/** The target parameter of a node that the 3D view and Teach edit, and where its value lives. */
export function targetOf(program: ProgramDoc, node: ProgramNode | undefined, info: NodeTypeInfo | undefined): TargetValue | null {
  if (!node || !info) return null;
  const t = targetParams(info.params_schema)[0];
  if (!t) return null;
  const params = (node.params ?? {}) as Record<string, Json>;
  for (const [name, s] of Object.entries(info.params_schema.properties ?? {})) {
    const v = params[name];
    if (hintOf(s).replaces === t.name && typeof v === "string" && v) {
      return { param: t.name, kind: t.kind, variable: v, value: ((program.variables ?? {}) as Record<string, Json>)[v] ?? null };
    }
  }
  return { param: t.name, kind: t.kind, variable: null, value: params[t.name] ?? null };
}

/** The frame an offset parameter is given in: the value of the parameter its schema names (`x-frame-param`), else its default. */
function offsetFrame(node: ProgramNode, info: NodeTypeInfo, param: string): "tool" | "world" {
  const name = hintOf(info.params_schema.properties?.[param] ?? {}).frameParam;
  const given = name ? ((node.params ?? {}) as Record<string, Json>)[name] ?? info.params_schema.properties?.[name]?.default : undefined;
  return given === "world" ? "world" : "tool";
}

/**
 * What a Relative move's offset is relative to: the motion nodes before it in its routine (back
 * to one that fixes the TCP — a pose, an object pose, joints — or to one whose target the program
 * does not fix, e.g. a pick: the steps then start from the robot's TCP now), oldest first.
 */
export function baseSteps(program: ProgramDoc, routine: EditorRoutine, node: ProgramNode, types: Map<string, NodeTypeInfo>): BaseStep[] {
  const steps: BaseStep[] = [];
  const seen = new Set<string>([node.id]);
  let cur = node.id;
  for (;;) {
    const into = routine.edges.find((e) => e.to === cur && !e.exception);
    const prev = into ? routine.nodes.find((n) => n.id === into.from) : undefined;
    if (!prev || seen.has(prev.id)) break;
    seen.add(prev.id);
    cur = prev.id;
    const info = types.get(prev.type);
    if (!info?.motion) continue;
    const t = targetOf(program, prev, info);
    if (!t) {
      // A motion node with no parameters does not move the TCP (e.g. Place object); any other
      // chooses its target when planned (a pick): the base is not known before.
      if (Object.keys(info.params_schema.properties ?? {}).length === 0) continue;
      break;
    }
    if (t.value === null || t.value === undefined) break;
    const pose = hintOf(info.params_schema.properties?.[t.param] ?? {}).pose;
    if (pose === "offset") {
      steps.unshift({ kind: "offset", value: t.value, frame: offsetFrame(prev, info, t.param), object_type: null });
      continue;
    }
    if (t.value && typeof t.value === "object" && !Array.isArray(t.value) && !("position" in t.value)) break; // one pose per object type
    steps.unshift({ kind: t.kind === "joints" ? "joints" : pose === "object" ? "object" : "pose", value: t.value, frame: "tool", object_type: null });
    break;
  }
  return steps;
}

/** What the 3D view shows for the selected node (its target, where the value lives, what an offset is relative to). */
export function sceneSelection(program: ProgramDoc, routine: EditorRoutine | undefined, node: ProgramNode | undefined, types: Map<string, NodeTypeInfo>): SelectRequest {
  const info = node ? types.get(node.type) : undefined;
  const t = targetOf(program, node, info);
  const offset = t && info ? hintOf(info.params_schema.properties?.[t.param] ?? {}).pose === "offset" : false;
  return {
    cell: program.cell,
    routine: routine?.name ?? null,
    node: t && node ? node.id : null,
    param: t?.param ?? null,
    kind: t?.kind ?? "none",
    value: t?.value ?? null,
    relative: offset && routine && node && info && t ? { frame: offsetFrame(node, info, t.param), base: baseSteps(program, routine, node, types) } : null,
    variable: t?.variable ?? null,
  };
}

/** Wait before opening the scene's stream again after it closed (ms). */
const RETRY_MS = 2000;

export function useSceneLink(opts: {
  /** Whether the 3D view is shown (nothing is selected in it otherwise). */
  shown: boolean;
  /** What the 3D view shows for the selection. */
  selection: SelectRequest;
  onParamEdited: (msg: ParamEditedMessage) => void;
  onRefused: (why: string) => void;
}): { connected: boolean } {
  const [connected, setConnected] = useState(false);
  const optsRef = useRef(opts);
  optsRef.current = opts;
  // The selection last sent (a gizmo edit echoes its own value: it is not sent back).
  const lastSent = useRef("");

  const { shown, selection } = opts;
  const key = JSON.stringify(selection);
  useEffect(() => {
    if (!shown || key === lastSent.current) return;
    lastSent.current = key;
    api.select(JSON.parse(key) as SelectRequest).catch(() => undefined);
  }, [shown, key]);

  useEffect(() => {
    let ws: WebSocket | null = null;
    let stop = false;
    let retry: ReturnType<typeof setTimeout> | undefined;
    // The first connection of this page is a new session: with no run going on its cell, the
    // view shows the cell at rest (not what an earlier session left). A reconnect is not.
    let first = true;
    const connect = () => {
      const cell = optsRef.current.selection.cell;
      const sock = new WebSocket(wsUrl(first && cell ? `api/scene/events?session=new&cell=${encodeURIComponent(cell)}` : "api/scene/events"));
      first = false;
      ws = sock;
      sock.onopen = () => setConnected(true);
      sock.onclose = () => {
        setConnected(false);
        if (!stop) retry = setTimeout(connect, RETRY_MS);
      };
      sock.onmessage = (m) => {
        const msg = JSON.parse(m.data as string) as ServerMessage;
        if (msg.type === "hello") {
          const refused = checkProtocol(msg.protocol);
          if (refused) {
            optsRef.current.onRefused(refused);
            stop = true;
            sock.close();
          }
        } else if (msg.type === "param_edited") {
          const sel = optsRef.current.selection;
          lastSent.current = JSON.stringify({ ...sel, value: msg.value ?? null });
          optsRef.current.onParamEdited(msg);
        }
      };
    };
    connect();
    return () => {
      stop = true;
      clearTimeout(retry);
      ws?.close();
    };
  }, []);
  return { connected };
}
