// Ports of a node (static from the catalog, dynamic for RoutineInvoke / PlannerSelect).
import type { CatalogPort, NodeTypeInfo, ProgramDoc, ProgramNode } from "./types";

export function routineExits(program: ProgramDoc, routine: string): string[] {
  const r = program.routines.find((x) => x.name === routine);
  if (!r) return [];
  const names: string[] = [];
  for (const n of r.nodes) {
    if (n.type === "RoutineExit") {
      const name = (n.params?.name as string | undefined) ?? "done";
      if (!names.includes(name)) names.push(name);
    }
  }
  return names;
}

export function nodePorts(node: ProgramNode, info: NodeTypeInfo | undefined, program: ProgramDoc): CatalogPort[] {
  if (!info) return [];
  const ports = [...info.ports];
  if (info.dynamic_ports === "routine_exits") {
    const callee = node.params?.routine as string | undefined;
    const r = program.routines.find((x) => x.name === callee);
    if (r) {
      for (const e of routineExits(program, r.name)) if (!ports.some((p) => p.name === e)) ports.push({ name: e, exception: false });
      if (r.kind === "plan" && !ports.some((p) => p.name === "PlanFailure")) ports.push({ name: "PlanFailure", exception: true });
    }
  } else if (info.dynamic_ports === "options") {
    const opts = node.params?.options;
    if (Array.isArray(opts)) for (const o of opts) if (typeof o === "string" && !ports.some((p) => p.name === o)) ports.push({ name: o, exception: false });
  }
  return ports;
}

export function freshId(type: string, taken: Set<string>): string {
  const base = type.replace(/([a-z])([A-Z])/g, "$1_$2").toLowerCase();
  for (let i = 1; ; i++) {
    const id = `${base}_${i}`;
    if (!taken.has(id)) return id;
  }
}
