// The program being edited, with its undo history: a reducer, so that every edit goes one way.
//
// Edits of one gesture coalesce into one undo step: an edit names its gesture (`group`, e.g.
// typing in one field, one drag of a card or of the 3D gizmo), and the edits after it with the
// same group replace the step instead of adding one, until the gesture ends (`end_group`: the
// field loses focus, the drag stops) or another edit comes.
import { freshId } from "../graph";
import type { EditorRoutine, Json, ProgramDoc, ProgramEdge, ProgramNode } from "../types";

/** Most undo steps kept. */
export const HISTORY_LIMIT = 200;

export interface ProgramState {
  doc: ProgramDoc;
  past: ProgramDoc[];
  future: ProgramDoc[];
  /** The gesture the last undo step belongs to, while it goes on; null: the next edit is a new step. */
  group: string | null;
  /** The document as last loaded or saved (null: never saved, e.g. imported). */
  saved: ProgramDoc | null;
}

export type ProgramAction =
  /** A document opened (or made new): the history starts again. `saved: false` for an import. */
  | { type: "load"; doc: ProgramDoc; saved?: boolean }
  /** An undoable edit of the document. */
  | { type: "edit"; update: (doc: ProgramDoc) => ProgramDoc; group?: string }
  /** The document `from`, completed without an undo step (positions laid out on open). */
  | { type: "settle"; from: ProgramDoc; doc: ProgramDoc }
  /** The gesture under way has ended: the next edit is a new undo step. */
  | { type: "end_group" }
  | { type: "undo" }
  | { type: "redo" }
  /** `doc` has been stored. */
  | { type: "saved"; doc: ProgramDoc };

export function initialProgram(doc: ProgramDoc): ProgramState {
  return { doc, past: [], future: [], group: null, saved: doc };
}

/** Whether the document has edits that are not stored. */
export const isDirty = (s: ProgramState) => s.doc !== s.saved;

export function programReducer(s: ProgramState, a: ProgramAction): ProgramState {
  switch (a.type) {
    case "load":
      return { doc: a.doc, past: [], future: [], group: null, saved: a.saved === false ? null : a.doc };
    case "edit": {
      const doc = a.update(s.doc);
      if (doc === s.doc) return s;
      const group = a.group ?? null;
      if (group !== null && group === s.group) return { ...s, doc, future: [] };
      return { ...s, doc, past: [...s.past, s.doc].slice(-HISTORY_LIMIT), future: [], group };
    }
    case "settle":
      if (s.doc !== a.from) return s;
      return { ...s, doc: a.doc, saved: s.saved === a.from ? a.doc : s.saved };
    case "end_group":
      return s.group === null ? s : { ...s, group: null };
    case "undo": {
      if (!s.past.length) return s;
      const prev = s.past[s.past.length - 1];
      return { ...s, doc: prev, past: s.past.slice(0, -1), future: [...s.future, s.doc], group: null };
    }
    case "redo": {
      if (!s.future.length) return s;
      const next = s.future[s.future.length - 1];
      return { ...s, doc: next, past: [...s.past, s.doc], future: s.future.slice(0, -1), group: null };
    }
    case "saved":
      return { ...s, saved: a.doc };
  }
}

// ------------------------------------------------------------------ edits (pure: a new document)

const clone = <T,>(x: T): T => JSON.parse(JSON.stringify(x)) as T;

/** `doc` with routine `name` changed by `fn` (on a copy); `doc` itself when there is no such routine. */
export function withRoutine(doc: ProgramDoc, name: string, fn: (r: EditorRoutine) => void): ProgramDoc {
  if (!doc.routines.some((r) => r.name === name)) return doc;
  const next = clone(doc);
  fn(next.routines.find((r) => r.name === name)!);
  return next;
}

/** `doc` with the parameters of node `id` of routine `routine` set to `params`. */
export function withParams(doc: ProgramDoc, routine: string, id: string, params: Record<string, Json>): ProgramDoc {
  const r = doc.routines.find((x) => x.name === routine);
  if (!r?.nodes.some((n) => n.id === id)) return doc;
  return withRoutine(doc, routine, (rr) => {
    const n = rr.nodes.find((x) => x.id === id)!;
    n.params = params;
  });
}

/** `doc` with the positions of some nodes of `routine` moved (rounded to whole pixels). */
export function withPositions(doc: ProgramDoc, routine: string, moves: { id: string; x: number; y: number }[]): ProgramDoc {
  return withRoutine(doc, routine, (r) => {
    for (const m of moves) {
      const n = r.nodes.find((x) => x.id === m.id);
      if (n) n.position = [Math.round(m.x), Math.round(m.y)];
    }
  });
}

/** `doc` without nodes `ids` of `routine` and the edges touching them. */
export function withoutNodes(doc: ProgramDoc, routine: string, ids: string[]): ProgramDoc {
  return withRoutine(doc, routine, (r) => {
    r.nodes = r.nodes.filter((n) => !ids.includes(n.id));
    r.edges = r.edges.filter((e) => !ids.includes(e.from) && !ids.includes(e.to));
    // the groups lose those nodes; a group left with none goes
    if (r.groups) r.groups = r.groups.map((g) => ({ ...g, nodes: (g.nodes ?? []).filter((n) => !ids.includes(n)) })).filter((g) => g.nodes.length > 0);
  });
}

/** A new routine named `name` of `kind`: its entry wired to an exit. */
export function newRoutine(name: string, kind: "routine" | "plan"): EditorRoutine {
  return {
    name,
    kind,
    nodes: [
      { id: "entry", type: kind === "plan" ? "PlanRoutineEntry" : "RoutineEntry", position: [0, 0] },
      { id: "exit", type: "RoutineExit", position: [0, 200] },
    ],
    edges: [{ from: "entry", port: "next", to: "exit" }],
  };
}

/** The first port of a node that is not an exception port (its "next"). */
export const mainPort = (ports: { name: string; exception: boolean }[]): string | undefined => ports.find((p) => !p.exception)?.name;

/** Whether node `id` of `r` has no edge in or out: only such a node is spliced onto a wire. */
export const isLoose = (r: EditorRoutine, id: string) => !r.edges.some((e) => e.from === id || e.to === id);

/**
 * `doc` with the loose node `id` put onto the wire leaving `from` by `port`: that wire now enters
 * `id`, and `id`'s `out` port goes where the wire went. `doc` itself when the wire is not there,
 * the node is not loose, or the wire leaves or enters the node itself.
 */
export function withSplice(doc: ProgramDoc, routine: string, id: string, wire: { from: string; port: string }, out: string): ProgramDoc {
  const r = doc.routines.find((x) => x.name === routine);
  const edge = r?.edges.find((e) => e.from === wire.from && e.port === wire.port);
  if (!r || !edge || edge.to === id || edge.from === id || !isLoose(r, id)) return doc;
  return withRoutine(doc, routine, (rr) => {
    const e = rr.edges.find((x) => x.from === wire.from && x.port === wire.port)!;
    const to = e.to;
    e.to = id;
    rr.edges.push({ from: id, port: out, to });
  });
}

/** `doc` with a wire from `from`'s `port` to `to` (replacing the wire that port had). */
export function withWire(doc: ProgramDoc, routine: string, from: string, port: string, to: string): ProgramDoc {
  return withRoutine(doc, routine, (r) => {
    r.edges = r.edges.filter((e) => !(e.from === from && e.port === port));
    r.edges.push({ from, port, to });
  });
}

/** Some nodes and the edges between them: what copy puts on the clipboard, and a snippet. */
export interface Piece {
  nodes: ProgramNode[];
  edges?: ProgramEdge[];
}

/** Fresh ids in routine `r` for the nodes of `piece` (old id → new id). */
export function pieceIds(r: EditorRoutine, piece: Piece): Map<string, string> {
  const taken = new Set(r.nodes.map((n) => n.id));
  const map = new Map<string, string>();
  for (const n of piece.nodes) {
    const id = freshId(n.type, taken);
    taken.add(id);
    map.set(n.id, id);
  }
  return map;
}

/** `doc` with `piece` added to `routine` under the ids `ids`, each node moved by `dx`, `dy`. */
export function withPiece(doc: ProgramDoc, routine: string, piece: Piece, ids: Map<string, string>, dx: number, dy: number): ProgramDoc {
  return withRoutine(doc, routine, (r) => {
    for (const n of piece.nodes) {
      const pos = n.position ?? [0, 0];
      r.nodes.push({ ...clone(n), id: ids.get(n.id)!, position: [Math.round(pos[0] + dx), Math.round(pos[1] + dy)] });
    }
    for (const e of piece.edges ?? []) if (ids.has(e.from) && ids.has(e.to)) r.edges.push({ ...e, from: ids.get(e.from)!, to: ids.get(e.to)! });
  });
}

export { clone };
