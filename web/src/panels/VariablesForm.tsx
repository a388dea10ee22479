// The program's variables as a form: one row per variable (name, type, initial value), added
// and removed. The program file keeps them as one JSON object (docs/language.md §1); the type
// is the editor's view of a value, read back from the value when a program opens.
import { useEffect, useRef, useState } from "react";
import { JointsField, PoseField } from "../ParamForm";
import "./VariablesForm.css";
import type { Json } from "../types";

export const VAR_TYPES = ["number", "integer", "boolean", "text", "pose", "joints", "list"] as const;
export type VarType = (typeof VAR_TYPES)[number];

/** What each type holds, as the type menu explains it. */
const TYPE_HELP: Record<VarType, string> = {
  number: "a number (metres, radians, seconds…)",
  integer: "a whole number, e.g. a counter",
  boolean: "true or false",
  text: "a text",
  pose: "a pose: position in mm, orientation as roll, pitch, yaw in degrees, in a frame of the cell",
  joints: "joint positions, in degrees",
  list: "any other JSON value: a list [1, 2], an object {\"a\": 1}, null",
};

/** Names the runtime keeps itself (docs/language.md §3), which a program cannot declare. */
const BUILTINS = new Set(["jps", "active_tool", "static_env", "picked_objects", "placed_objects"]);
const NAME_RE = /^[A-Za-z][A-Za-z0-9_]*$/;

export interface VarRow {
  name: string;
  type: VarType;
  value: Json;
  /** The value as typed, while it does not parse (number, integer, list). */
  text?: string;
}

const isPose = (v: Json): boolean => !!v && typeof v === "object" && !Array.isArray(v) && "position" in v && "orientation" in v;

/** The type a value is shown as. */
export function typeOf(v: Json): VarType {
  if (typeof v === "boolean") return "boolean";
  if (typeof v === "number") return Number.isInteger(v) ? "integer" : "number";
  if (typeof v === "string") return "text";
  if (isPose(v)) return "pose";
  return "list";
}

/** The value of `old` turned into type `t` (what it can keep of it). */
export function convert(old: Json, t: VarType): Json {
  switch (t) {
    case "number": {
      const n = typeof old === "number" ? old : parseFloat(String(old));
      return Number.isFinite(n) ? n : 0;
    }
    case "integer": {
      const n = typeof old === "number" ? old : parseFloat(String(old));
      return Number.isFinite(n) ? Math.round(n) : 0;
    }
    case "boolean":
      return old === true || old === "true" || (typeof old === "number" && old !== 0);
    case "text":
      return typeof old === "string" ? old : old === null || typeof old === "object" ? "" : String(old);
    case "pose":
      return isPose(old) ? old : { position: [0, 0, 0], orientation: [1, 0, 0, 0] };
    case "joints":
      return Array.isArray(old) && old.every((x) => typeof x === "number") && old.length ? old : [0, 0, 0, 0, 0, 0];
    case "list":
      return old;
  }
}

export function rowsOf(vars: Record<string, Json>, types: Record<string, VarType> = {}): VarRow[] {
  return Object.entries(vars).map(([name, value]) => {
    const kept = types[name];
    const type = kept && typeOf(convert(value, kept)) === typeOf(value) && (kept !== "joints" || Array.isArray(value)) ? kept : typeOf(value);
    return { name, type, value };
  });
}

/** What is wrong with row `i` of `rows` (null: nothing). */
export function rowError(rows: VarRow[], i: number): string | null {
  const r = rows[i];
  if (!r.name) return "give the variable a name";
  if (!NAME_RE.test(r.name)) return r.name.startsWith("_") ? "names starting with _ are reserved" : "a name uses letters, digits and _, and starts with a letter";
  if (BUILTINS.has(r.name) || r.name.endsWith("_perception")) return `${r.name} is kept by the runtime; choose another name`;
  if (rows.findIndex((o) => o.name === r.name) !== i) return `${r.name} is there twice`;
  if (r.text !== undefined && parsed(r.type, r.text) === undefined) {
    if (r.type === "number") return "not a number";
    if (r.type === "integer") return "not a whole number";
    if (r.type === "list") return "not a JSON value";
  }
  return null;
}

/** The value text `t` gives a number, integer or list variable (undefined: none). */
function parsed(type: VarType, t: string): Json | undefined {
  if (type === "list") {
    try {
      return JSON.parse(t) as Json;
    } catch {
      return undefined;
    }
  }
  const n = Number(t);
  return t.trim() !== "" && Number.isFinite(n) && (type !== "integer" || Number.isInteger(n)) ? n : undefined;
}

/** The variables object of the rows that have no error. */
export function varsOf(rows: VarRow[]): Record<string, Json> {
  const out: Record<string, Json> = {};
  rows.forEach((r, i) => {
    if (rowError(rows, i) === null) out[r.name] = r.value;
  });
  return out;
}

const same = (a: unknown, b: unknown) => JSON.stringify(a) === JSON.stringify(b);

function ValueInput(props: { row: VarRow; testid: string; frames?: string[]; onChange: (value: Json, text?: string) => void; onBlur: () => void }) {
  const { row, testid } = props;
  if (row.type === "boolean") {
    return <input type="checkbox" data-testid={testid} checked={row.value === true} onChange={(e) => props.onChange(e.target.checked)} />;
  }
  if (row.type === "pose") return <PoseField value={row.value} testid={testid} frames={props.frames} onChange={(v) => props.onChange(v)} />;
  if (row.type === "joints") return <JointsField value={row.value} testid={testid} n={Array.isArray(row.value) ? row.value.length : 6} onChange={(v) => props.onChange(v)} />;
  if (row.type === "text") return <input type="text" data-testid={testid} value={String(row.value ?? "")} onChange={(e) => props.onChange(e.target.value)} />;
  const shown = row.text ?? (row.type === "list" ? JSON.stringify(row.value) : String(row.value));
  return (
    <input
      type="text"
      inputMode={row.type === "list" ? undefined : "decimal"}
      data-testid={testid}
      value={shown}
      placeholder={row.type === "list" ? "[1, 2, 3]" : "0"}
      onChange={(e) => {
        // what is typed stays as typed ("1." on the way to "1.5"); the value follows when it parses
        const t = e.target.value;
        const v = parsed(row.type, t);
        props.onChange(v === undefined ? row.value : v, t);
      }}
      onBlur={props.onBlur}
    />
  );
}

export function VariablesForm(props: { variables: Record<string, Json>; frames?: string[]; onChange: (v: Record<string, Json>) => void }) {
  const [rows, setRows] = useState<VarRow[]>(() => rowsOf(props.variables));
  // The types chosen here, kept while the value still fits them (a list of numbers shown as joints).
  const types = useRef<Record<string, VarType>>({});
  const pushed = useRef<Record<string, Json>>(props.variables);
  useEffect(() => {
    // The document changed elsewhere (undo, another program opened): show its variables.
    if (!same(props.variables, pushed.current)) {
      pushed.current = props.variables;
      setRows(rowsOf(props.variables, types.current));
    }
  }, [props.variables]);
  const update = (next: VarRow[]) => {
    setRows(next);
    next.forEach((r) => (types.current[r.name] = r.type));
    const vars = varsOf(next);
    if (!same(vars, pushed.current)) {
      pushed.current = vars;
      props.onChange(vars);
    }
  };
  const set = (i: number, patch: Partial<VarRow>) => update(rows.map((r, j) => (j === i ? { ...r, ...patch } : r)));
  const freeName = () => {
    for (let k = rows.length + 1; ; k++) if (!rows.some((r) => r.name === `var${k}`)) return `var${k}`;
  };
  return (
    <div className="vars-form" data-testid="variables-form">
      {rows.length === 0 && <div className="muted">No variables yet.</div>}
      {rows.map((r, i) => {
        const err = rowError(rows, i);
        return (
          <div className={`var-row${err ? " bad" : ""}`} key={i} data-testid={`var-row-${i}`} data-name={r.name}>
            <div className="row">
              <input type="text" className="var-name" data-testid={`var-name-${i}`} value={r.name} placeholder="name" aria-label="variable name" onChange={(e) => set(i, { name: e.target.value.trim() })} />
              <select data-testid={`var-type-${i}`} value={r.type} aria-label="type" title={TYPE_HELP[r.type]} onChange={(e) => {
                const t = e.target.value as VarType;
                set(i, { type: t, value: convert(r.value, t), text: undefined });
              }}>
                {VAR_TYPES.map((t) => (
                  <option key={t} value={t} title={TYPE_HELP[t]}>
                    {t}
                  </option>
                ))}
              </select>
              <button title={`remove ${r.name || "this variable"}`} data-testid={`var-remove-${i}`} onClick={() => update(rows.filter((_, j) => j !== i))}>
                ✕
              </button>
            </div>
            <ValueInput
              row={r}
              testid={`var-value-${i}`}
              frames={props.frames}
              onChange={(value, text) => set(i, { value, text })}
              onBlur={() => r.text !== undefined && parsed(r.type, r.text) !== undefined && set(i, { text: undefined })}
            />
            {err && (
              <div className="error" data-testid={`var-error-${i}`}>
                {err}
                {" (not kept until fixed)"}
              </div>
            )}
          </div>
        );
      })}
      <button data-testid="var-add" onClick={() => update([...rows, { name: freeName(), type: "integer", value: 0 }])}>
        + variable
      </button>
    </div>
  );
}
