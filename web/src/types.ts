// The program document (docs/language.md §1) and the node catalog (GET /api/catalog).

export type Json = null | boolean | number | string | Json[] | { [k: string]: Json };

export interface ProgramNode {
  id: string;
  type: string;
  params?: Record<string, Json>;
  position?: [number, number];
  label?: string;
  comment?: string;
  collapsed?: boolean;
  [k: string]: unknown;
}

export interface ProgramEdge {
  from: string;
  port: string;
  to: string;
  exception?: boolean;
  [k: string]: unknown;
}

export interface Routine {
  name: string;
  kind: "routine" | "plan";
  nodes: ProgramNode[];
  edges: ProgramEdge[];
  [k: string]: unknown;
}

export interface ProgramDoc {
  format: string;
  name: string;
  cell: string;
  variables?: Record<string, Json>;
  routines: Routine[];
  [k: string]: unknown;
}

export interface CatalogPort {
  name: string;
  exception: boolean;
}

export interface NodeTypeInfo {
  type: string;
  family: string;
  title: string;
  doc: string;
  ports: CatalogPort[];
  dynamic_ports: null | "routine_exits" | "options";
  params_schema: JsonSchema;
  allowed_in: "any" | "plan" | "routine" | "entry";
  sugar: boolean;
  motion: boolean;
}

export interface Catalog {
  version: number;
  families: string[];
  node_types: NodeTypeInfo[];
}

export interface JsonSchema {
  type?: string | string[];
  title?: string;
  description?: string;
  default?: Json;
  enum?: Json[];
  const?: Json;
  properties?: Record<string, JsonSchema>;
  required?: string[];
  items?: JsonSchema;
  prefixItems?: JsonSchema[];
  minItems?: number;
  maxItems?: number;
  anyOf?: JsonSchema[];
  oneOf?: JsonSchema[];
  allOf?: JsonSchema[];
  $ref?: string;
  $defs?: Record<string, JsonSchema>;
  minimum?: number;
  maximum?: number;
  exclusiveMinimum?: number;
  exclusiveMaximum?: number;
  additionalProperties?: boolean | JsonSchema;
  [k: string]: unknown;
}

export const PROGRAM_FORMAT = "kilobot.program/1";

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
