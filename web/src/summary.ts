// The key parameters of a node in a few short lines, for its card on the canvas.
import type { Json } from "./types";

const MAX_LINES = 3;
const MAX_CHARS = 36;

const num = (v: number) => (Number.isInteger(v) ? String(v) : v.toFixed(3).replace(/0+$/, "").replace(/\.$/, ""));

function short(v: Json): string | null {
  if (v === null) return null;
  if (typeof v === "number") return num(v);
  if (typeof v === "boolean") return v ? "on" : "off";
  if (typeof v === "string") return v;
  if (Array.isArray(v)) {
    if (v.length <= 7 && v.every((x) => typeof x === "number")) return `[${(v as number[]).map(num).join(", ")}]`;
    return `${v.length} items`;
  }
  const o = v as Record<string, Json>;
  if (Array.isArray(o.position) && o.position.every((x) => typeof x === "number")) {
    const p = o.position as number[];
    return `(${p.map((x) => num(x)).join(", ")}) m`;
  }
  if (typeof o.kind === "string") return o.kind;
  if (typeof o.name === "string") return o.name;
  return null;
}

const NICE: Record<string, string> = {
  trajectory_config: "path",
  counter_var: "counter",
  srv_id: "service",
  target_var: "target",
};

function clip(s: string): string {
  return s.length > MAX_CHARS ? s.slice(0, MAX_CHARS - 1) + "…" : s;
}

/** At most three "name: value" lines for the node's parameters, most telling first. */
export function summarize(params: Record<string, Json> | undefined): string[] {
  const p = params ?? {};
  const lines: string[] = [];
  // Expressions and messages say most about a node; paths and services least.
  const order = (k: string) => (["condition", "message", "routine", "value", "var", "seconds", "offset", "target_var", "limit"].includes(k) ? 0 : ["trajectory_config", "srv_id"].includes(k) ? 2 : 1);
  for (const k of Object.keys(p).sort((a, b) => order(a) - order(b))) {
    const s = short(p[k]);
    if (s === null || s === "") continue;
    lines.push(clip(`${NICE[k] ?? k}: ${s}`));
    if (lines.length >= MAX_LINES) break;
  }
  return lines;
}
