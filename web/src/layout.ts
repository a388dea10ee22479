// Auto-layout of a routine (ELK layered, top to bottom, out-ports in their drawn order) and the
// loop edges that go back up the flow.
import type { ELK, ElkNode } from "elkjs/lib/elk-api";
import { nodePorts } from "./graph";
import { summarize } from "./summary";
import type { CatalogPort, EditorRoutine, NodeTypeInfo, ProgramDoc, ProgramNode } from "./types";

/** A node as the layout sees it: its size and its out-ports, in the order they are drawn. */
export interface LayoutNode {
  id: string;
  width: number;
  height: number;
  ports: string[];
  entry: boolean;
}

/** A connection from a node's out-port to another node. */
export interface LayoutEdge {
  from: string;
  port: string;
  to: string;
}

export const edgeKey = (e: LayoutEdge) => `${e.from}:${e.port}`;

/** Card width of every node on the canvas (px); the CSS uses the same figure. */
export const NODE_WIDTH = 240;

/** Height of a card before it has been measured (matches app.css): head, summary lines, ports. */
export function estimateHeight(summaryLines: number, hasPorts: boolean): number {
  // Measured in Chromium: 60 px of borders, title, subtitle and port-row padding.
  return 60 + (hasPorts ? 15 : 0) + (summaryLines ? 5 + summaryLines * 16 : 0);
}

/**
 * The edges that close a loop: found by a depth-first walk from the entry nodes that follows
 * out-ports in their drawn order; an edge to a node still on the walk's path goes back up.
 */
export function backEdges(nodes: LayoutNode[], edges: LayoutEdge[]): Set<string> {
  const byId = new Map(nodes.map((n) => [n.id, n]));
  const out = new Map<string, LayoutEdge[]>();
  for (const e of edges) {
    if (!byId.has(e.from) || !byId.has(e.to)) continue;
    out.set(e.from, [...(out.get(e.from) ?? []), e]);
  }
  const rank = (n: LayoutNode, port: string) => {
    const i = n.ports.indexOf(port);
    return i < 0 ? n.ports.length : i;
  };
  for (const [from, list] of out) {
    const n = byId.get(from)!;
    list.sort((a, b) => rank(n, a.port) - rank(n, b.port));
  }
  const state = new Map<string, 1 | 2>(); // 1 on the path, 2 done
  const back = new Set<string>();
  const visit = (start: string) => {
    // Iterative, so that long chains do not exhaust the stack.
    const stack: { id: string; i: number }[] = [{ id: start, i: 0 }];
    state.set(start, 1);
    while (stack.length) {
      const top = stack[stack.length - 1];
      const list = out.get(top.id) ?? [];
      if (top.i >= list.length) {
        state.set(top.id, 2);
        stack.pop();
        continue;
      }
      const e = list[top.i++];
      const s = state.get(e.to);
      if (s === 1) back.add(edgeKey(e));
      else if (s === undefined) {
        state.set(e.to, 1);
        stack.push({ id: e.to, i: 0 });
      }
    }
  };
  const hasIn = new Set(edges.map((e) => e.to));
  const starts = [...nodes.filter((n) => n.entry), ...nodes.filter((n) => !n.entry && !hasIn.has(n.id)), ...nodes];
  for (const n of starts) if (!state.has(n.id)) visit(n.id);
  return back;
}

let elk: ELK | null = null;

/** The layout engine, loaded on first use (it is large, and most sessions never need it). */
async function engine(): Promise<ELK> {
  if (!elk) {
    const { default: Elk } = await import("elkjs/lib/elk.bundled.js");
    elk = new Elk();
  }
  return elk;
}

/**
 * Positions (top-left corners, px) of every node: a layered top-to-bottom layout of the forward
 * edges, the out-ports of a node fixed left to right in their drawn order, so that branches do not
 * cross; loop edges are left out so that they do not bend the flow (they are drawn to the side).
 */
export async function autoLayout(nodes: LayoutNode[], edges: LayoutEdge[]): Promise<Map<string, [number, number]>> {
  const back = backEdges(nodes, edges);
  const byId = new Map(nodes.map((n) => [n.id, n]));
  const forward = edges.filter((e) => byId.has(e.from) && byId.has(e.to) && e.from !== e.to && !back.has(edgeKey(e)));
  // Model order = the order of a depth-first walk, so that the main path stays on the left.
  const order = new Map<string, number>();
  const walk = (id: string) => {
    if (order.has(id)) return;
    order.set(id, order.size);
    const n = byId.get(id)!;
    const outs = forward.filter((e) => e.from === id).sort((a, b) => n.ports.indexOf(a.port) - n.ports.indexOf(b.port));
    for (const e of outs) walk(e.to);
  };
  for (const n of nodes) if (n.entry) walk(n.id);
  for (const n of nodes) walk(n.id);
  const sorted = [...nodes].sort((a, b) => order.get(a.id)! - order.get(b.id)!);
  const graph: ElkNode = {
    id: "root",
    layoutOptions: {
      "elk.algorithm": "layered",
      "elk.direction": "DOWN",
      "elk.spacing.nodeNode": "48",
      "elk.layered.spacing.nodeNodeBetweenLayers": "52",
      "elk.spacing.edgeNode": "24",
      "elk.spacing.edgeEdge": "14",
      "elk.layered.considerModelOrder.strategy": "NODES_AND_EDGES",
      "elk.layered.nodePlacement.strategy": "BRANDES_KOEPF",
      "elk.layered.nodePlacement.bk.fixedAlignment": "BALANCED",
      "elk.layered.crossingMinimization.forceNodeModelOrder": "false",
    },
    children: sorted.map((n) => ({
      id: n.id,
      width: n.width,
      height: n.height,
      layoutOptions: { "elk.portConstraints": "FIXED_ORDER" },
      ports: [
        { id: `${n.id}::in`, width: 1, height: 1, layoutOptions: { "elk.port.side": "NORTH", "elk.port.index": "0" } },
        ...n.ports.map((p, i) => ({
          id: `${n.id}::${p}`,
          width: 1,
          height: 1,
          // South ports are numbered clockwise, i.e. right to left.
          layoutOptions: { "elk.port.side": "SOUTH", "elk.port.index": String(n.ports.length - i) },
        })),
      ],
    })),
    edges: forward
      .filter((e) => byId.get(e.from)!.ports.includes(e.port))
      .map((e, i) => ({ id: `e${i}`, sources: [`${e.from}::${e.port}`], targets: [`${e.to}::in`] })),
  };
  const out = await (await engine()).layout(graph);
  const pos = new Map<string, [number, number]>();
  let minX = Infinity;
  let minY = Infinity;
  for (const c of out.children ?? []) {
    minX = Math.min(minX, c.x ?? 0);
    minY = Math.min(minY, c.y ?? 0);
  }
  for (const c of out.children ?? []) pos.set(c.id, [Math.round((c.x ?? 0) - minX), Math.round((c.y ?? 0) - minY)]);
  return pos;
}

/** True when some node of the routine has no position (such a routine is laid out on open). */
export function needsLayout(nodes: { position?: unknown }[]): boolean {
  return nodes.some((n) => !Array.isArray(n.position) || n.position.length !== 2);
}

/** Size of a node's card on the canvas: as measured when known, else estimated. */
export type SizeOf = (node: ProgramNode, ports: CatalogPort[]) => { width: number; height: number };

export const estimatedSize: SizeOf = (node, ports) => ({
  width: NODE_WIDTH,
  height: estimateHeight(summarize(node.params).length, ports.length > 0),
});

/** Auto-layout positions of one routine of a program, with ports from the node catalog. */
export function layoutRoutine(
  program: ProgramDoc,
  routine: EditorRoutine,
  types: Map<string, NodeTypeInfo>,
  sizeOf: SizeOf = estimatedSize,
): Promise<Map<string, [number, number]>> {
  const nodes: LayoutNode[] = routine.nodes.map((n) => {
    const info = types.get(n.type);
    const ports = nodePorts(n, info, program);
    const size = sizeOf(n, ports);
    const names = ports.map((p) => p.name);
    // Ports the catalog does not know (yet) are still laid out, after the known ones.
    for (const e of routine.edges) if (e.from === n.id && !names.includes(e.port)) names.push(e.port);
    return {
      id: n.id,
      width: size.width,
      height: size.height,
      ports: names,
      entry: n.type === "RoutineEntry" || n.type === "PlanRoutineEntry" || info?.allowed_in === "entry",
    };
  });
  return autoLayout(nodes, routine.edges);
}
