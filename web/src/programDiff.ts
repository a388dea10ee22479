// What differs between two versions of a program, in the words of the editor: routines, nodes
// (type, label, each parameter, moved), wires, variables and the cell. Used where two versions
// meet: a save refused because someone else saved (409), and the program's history.
import type { ProgramDoc, ProgramNode } from "./types";

export interface DiffItem {
  /** What the line is about: `cell`, `variable`, `routine`, `node`, `param`, `wire`, `position`. */
  kind: "cell" | "variable" | "routine" | "node" | "param" | "wire" | "position" | "program";
  routine?: string;
  node?: string;
  /** The name of what differs, e.g. the parameter (`trajectory.speed`) or the variable. */
  name: string;
  /** Its value in the first version (`a`); undefined: not there. */
  a?: string;
  /** Its value in the second version (`b`); undefined: not there. */
  b?: string;
}

/** A value as a short text (JSON, cut at `max` characters). */
export function shortValue(v: unknown, max = 80): string {
  if (v === undefined) return "—";
  const t = typeof v === "string" ? JSON.stringify(v) : JSON.stringify(v) ?? String(v);
  return t.length > max ? `${t.slice(0, max - 1)}…` : t;
}

const same = (x: unknown, y: unknown) => JSON.stringify(x) === JSON.stringify(y);

const isObject = (v: unknown): v is Record<string, unknown> => !!v && typeof v === "object" && !Array.isArray(v);

/** The parameters that differ, by dotted path (nested objects are gone into, lists are not). */
function paramDiff(a: unknown, b: unknown, path: string, out: [string, unknown, unknown][]): void {
  if (same(a, b)) return;
  if (isObject(a) && isObject(b)) {
    for (const k of [...new Set([...Object.keys(a), ...Object.keys(b)])].sort()) paramDiff(a[k], b[k], path ? `${path}.${k}` : k, out);
    return;
  }
  out.push([path, a, b]);
}

const nodeName = (n: ProgramNode) => n.label || n.type;
const wire = (e: { from: string; port: string; to: string }) => `${e.from}.${e.port} → ${e.to}`;

/** Every difference from program `a` to program `b`, routine by routine, in a stable order. */
export function diffPrograms(a: ProgramDoc, b: ProgramDoc): DiffItem[] {
  const out: DiffItem[] = [];
  if (a.cell !== b.cell) out.push({ kind: "cell", name: "cell", a: a.cell, b: b.cell });
  // Whatever else the program holds (its description, patterns…), key by key.
  const known = new Set(["format", "name", "cell", "variables", "routines"]);
  const pa = a as Record<string, unknown>;
  const pb = b as Record<string, unknown>;
  for (const k of [...new Set([...Object.keys(pa), ...Object.keys(pb)])].filter((k) => !known.has(k)).sort()) {
    if (!same(pa[k], pb[k])) out.push({ kind: "program", name: k, a: pa[k] === undefined ? undefined : shortValue(pa[k]), b: pb[k] === undefined ? undefined : shortValue(pb[k]) });
  }
  const va = (a.variables ?? {}) as Record<string, unknown>;
  const vb = (b.variables ?? {}) as Record<string, unknown>;
  for (const k of [...new Set([...Object.keys(va), ...Object.keys(vb)])].sort()) {
    if (!same(va[k], vb[k])) out.push({ kind: "variable", name: k, a: k in va ? shortValue(va[k]) : undefined, b: k in vb ? shortValue(vb[k]) : undefined });
  }
  const names = [...new Set([...a.routines.map((r) => r.name), ...b.routines.map((r) => r.name)])];
  for (const rn of names) {
    const ra = a.routines.find((r) => r.name === rn);
    const rb = b.routines.find((r) => r.name === rn);
    if (!ra || !rb) {
      const r = (ra ?? rb)!;
      const what = `${r.kind === "plan" ? "plan-routine" : "routine"}, ${r.nodes.length} nodes`;
      out.push({ kind: "routine", routine: rn, name: rn, a: ra ? what : undefined, b: rb ? what : undefined });
      continue;
    }
    if (ra.kind !== rb.kind) out.push({ kind: "routine", routine: rn, name: "kind", a: ra.kind, b: rb.kind });
    for (const key of ["plan_budget_s", "description"] as const) {
      const x = (ra as unknown as Record<string, unknown>)[key];
      const y = (rb as unknown as Record<string, unknown>)[key];
      if (!same(x, y)) out.push({ kind: "routine", routine: rn, name: key, a: x === undefined ? undefined : shortValue(x), b: y === undefined ? undefined : shortValue(y) });
    }
    const ids = [...new Set([...ra.nodes.map((n) => n.id), ...rb.nodes.map((n) => n.id)])];
    for (const id of ids) {
      const na = ra.nodes.find((n) => n.id === id);
      const nb = rb.nodes.find((n) => n.id === id);
      if (!na || !nb) {
        out.push({ kind: "node", routine: rn, node: id, name: nodeName((na ?? nb)!), a: na ? na.type : undefined, b: nb ? nb.type : undefined });
        continue;
      }
      if (na.type !== nb.type) out.push({ kind: "node", routine: rn, node: id, name: "type", a: na.type, b: nb.type });
      for (const key of ["label", "comment"] as const) {
        if ((na[key] ?? "") !== (nb[key] ?? "")) out.push({ kind: "node", routine: rn, node: id, name: key, a: shortValue(na[key] ?? ""), b: shortValue(nb[key] ?? "") });
      }
      const params: [string, unknown, unknown][] = [];
      paramDiff(na.params ?? {}, nb.params ?? {}, "", params);
      for (const [path, x, y] of params) out.push({ kind: "param", routine: rn, node: id, name: path, a: x === undefined ? undefined : shortValue(x), b: y === undefined ? undefined : shortValue(y) });
      if (!same(na.position ?? null, nb.position ?? null)) out.push({ kind: "position", routine: rn, node: id, name: "position", a: shortValue(na.position ?? null), b: shortValue(nb.position ?? null) });
    }
    const wa = new Set(ra.edges.map(wire));
    const wb = new Set(rb.edges.map(wire));
    for (const w of [...new Set([...wa, ...wb])]) {
      if (wa.has(w) !== wb.has(w)) out.push({ kind: "wire", routine: rn, name: w, a: wa.has(w) ? "wired" : undefined, b: wb.has(w) ? "wired" : undefined });
    }
  }
  return out;
}

/** One line of a difference, e.g. `main / pick: trajectory.speed`. */
export function diffWhere(d: DiffItem): string {
  const at = [d.routine, d.node].filter(Boolean).join(" / ");
  if (d.kind === "routine" && d.name === d.routine) return `routine ${d.routine}`;
  if (d.kind === "node" && d.node && !["type", "label", "comment"].includes(d.name)) return `${d.routine} / node ${d.node} (${d.name})`;
  if (d.kind === "variable") return `variable ${d.name}`;
  if (d.kind === "wire") return `${d.routine}: wire ${d.name}`;
  return at ? `${at}: ${d.name}` : d.name;
}
