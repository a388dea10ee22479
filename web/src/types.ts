// The program document (docs/language.md §1) and the node catalog (GET /api/catalog) are
// generated from the server's models (generated/api.ts). Here: the editor's names for them,
// the program as the editor holds it, and the empty program it starts from.
import type { CatalogResponse, Edge, Node, Program, Routine } from "./generated/api";

export type { CatalogPort, FunctorInfo, Json, JsonSchema, NodeTypeInfo } from "./generated/api";

export type Catalog = CatalogResponse;
export type ProgramNode = Node;
export type ProgramEdge = Edge;

/** A routine as the editor holds it: kind, nodes and edges always there (see {@link editorProgram}). */
export interface EditorRoutine extends Routine {
  kind: NonNullable<Routine["kind"]>;
  nodes: Node[];
  edges: Edge[];
}

/** A program as the editor holds it: format, name and its routines' lists always there. */
export interface ProgramDoc extends Program {
  format: NonNullable<Program["format"]>;
  name: string;
  routines: EditorRoutine[];
}

export const PROGRAM_FORMAT: ProgramDoc["format"] = "kilobot.program/1";

/** The program the editor holds for a document: what the file leaves out, at its default. */
export function editorProgram(doc: Program): ProgramDoc {
  return {
    ...doc,
    format: doc.format ?? PROGRAM_FORMAT,
    name: doc.name ?? "untitled",
    routines: doc.routines.map((r) => ({ ...r, kind: r.kind ?? "routine", nodes: r.nodes ?? [], edges: r.edges ?? [] })),
  };
}

export function emptyProgram(name: string, cell: string): ProgramDoc {
  return {
    format: PROGRAM_FORMAT,
    name,
    cell,
    variables: {},
    routines: [
      {
        name: "main",
        kind: "routine",
        nodes: [
          { id: "entry", type: "RoutineEntry", position: [0, 0] },
          { id: "end", type: "RoutineExit", position: [0, 200] },
        ],
        edges: [{ from: "entry", port: "next", to: "end" }],
      },
    ],
  };
}
