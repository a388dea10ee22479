// A small form generated from a node type's JSON schema (field descriptions are the help).
import { useEffect, useState } from "react";
import type { ReachResponse } from "./generated/api";
import type { Json, JsonSchema } from "./types";

/** Lists of values a field may offer, by kind: `routines`, `services`, `variables`, `frames`, `object_types`. */
export type Choices = Record<string, string[]>;

/**
 * How a parameter is edited, as its schema states it (the server's `json_schema_extra`):
 * `x-widget: "joints"` (joint positions, shown in degrees, taught from the robot) and
 * `x-choices: <kind>` (a text field that offers the values of {@link Choices}).
 */
export interface ParamHint {
  widget?: "joints";
  choices?: string;
  /** `x-pose`: what a pose is the pose of — `object` (the held object, not the TCP), `offset` (relative to the previous target). */
  pose?: "object" | "offset";
  /** `x-replaces`: a variable's name that, when set, is used instead of this other parameter. */
  replaces?: string;
  /** `x-frame-param`: for an offset, the parameter naming the frame it is given in (`tool`, `world`). */
  frameParam?: string;
}

/** The hint of a parameter with schema `s` (the `x-…` keys of the field itself). */
export function hintOf(s: JsonSchema): ParamHint {
  const widget = s["x-widget"];
  const choices = s["x-choices"];
  const pose = s["x-pose"];
  const replaces = s["x-replaces"];
  const frameParam = s["x-frame-param"];
  return {
    widget: widget === "joints" ? "joints" : undefined,
    choices: typeof choices === "string" ? choices : undefined,
    pose: pose === "object" || pose === "offset" ? pose : undefined,
    replaces: typeof replaces === "string" ? replaces : undefined,
    frameParam: typeof frameParam === "string" ? frameParam : undefined,
  };
}

/** What pose parameter `name` of a node type's schema is the pose of (its `x-pose`), if it says. */
export function poseKindOf(schema: JsonSchema, name: string): ParamHint["pose"] {
  const p = schema.properties?.[name];
  return p ? hintOf(p).pose : undefined;
}

interface Ctx {
  root: JsonSchema;
  /** Values text fields offer, by kind (see {@link ParamHint}). */
  choices?: Choices;
  onTeach?: (kind: "pose" | "joints", path: string[]) => void;
  onFocusPose?: (path: string[], kind: "pose" | "joints") => void;
  /** Asks whether the robot reaches the pose at `path` (shown next to the pose). */
  reach?: (path: string[], value: Json) => Promise<ReachResponse>;
}

/** The robot's answer for a pose (IK), asked a moment after the pose last changed. */
function ReachBadge(props: { path: string[]; value: Json | undefined; ask: NonNullable<Ctx["reach"]>; testid: string }) {
  const [answer, setAnswer] = useState<{ key: string; ok: boolean | null; text: string } | null>(null);
  const key = JSON.stringify(props.value ?? null);
  const { ask, path } = props;
  const where = path.join(".");
  useEffect(() => {
    if (props.value === undefined || props.value === null) return;
    let live = true;
    const t = setTimeout(() => {
      ask(where.split("."), JSON.parse(key) as Json)
        .then((r) => live && setAnswer({ key, ok: r.reachable, text: r.message }))
        .catch((e: Error) => live && setAnswer({ key, ok: null, text: e.message }));
    }, 250);
    return () => {
      live = false;
      clearTimeout(t);
    };
  }, [key, ask, where, props.value]);
  if (props.value === undefined || props.value === null || !answer || answer.key !== key) return null;
  return (
    <div className={`reach ${answer.ok === true ? "ok" : answer.ok === false ? "no" : ""}`} data-testid={`${props.testid}-reach`} data-reachable={answer.ok === null ? "" : answer.ok ? "1" : "0"} title="By the inverse kinematics of the cell's robot (collisions are for the planner to find)">
      {answer.ok === true ? "✓ " : answer.ok === false ? "✕ " : ""}
      {answer.text}
    </div>
  );
}

export function resolve(s: JsonSchema, root: JsonSchema): JsonSchema {
  let cur = s;
  for (let i = 0; i < 8 && cur.$ref; i++) {
    const name = cur.$ref.split("/").pop() ?? "";
    const target = root.$defs?.[name];
    if (!target) break;
    const { $ref: _ref, ...rest } = cur;
    void _ref;
    cur = { ...target, ...rest };
  }
  if (cur.allOf && cur.allOf.length === 1) {
    const { allOf, ...rest } = cur;
    cur = { ...resolve(allOf[0], root), ...rest };
  }
  return cur;
}

/** The non-null alternative of an optional field (`anyOf: [X, null]`). */
function unwrapOptional(s: JsonSchema, root: JsonSchema): { schema: JsonSchema; nullable: boolean } {
  const alts = s.anyOf ?? s.oneOf;
  if (alts) {
    const nonNull = alts.filter((a) => a.type !== "null");
    const pose = nonNull.find((a) => {
      const r = resolve(a, root);
      return !!r.properties && "position" in r.properties && "orientation" in r.properties;
    });
    if (nonNull.length > 1 && pose) {
      // e.g. "a pose, or a map object type → pose": edited as a pose, or as one pose per type.
      return { schema: { ...resolve(pose, root), description: s.description, default: s.default, title: s.title, "x-alternatives": true }, nullable: nonNull.length < alts.length };
    }
    if (nonNull.length === 1 && nonNull.length < alts.length) {
      return { schema: { ...resolve(nonNull[0], root), description: s.description, default: s.default, title: s.title }, nullable: true };
    }
  }
  return { schema: resolve(s, root), nullable: false };
}

export function isPoseSchema(s: JsonSchema, root: JsonSchema): boolean {
  const r = unwrapOptional(s, root).schema;
  return !!r.properties && "position" in r.properties && "orientation" in r.properties;
}

export function isJointsSchema(s: JsonSchema, root: JsonSchema): boolean {
  const r = unwrapOptional(s, root).schema;
  const t = r.items ? resolve(r.items, root).type : undefined;
  return r.type === "array" && (t === "number" || t === "integer") && hintOf(s).widget === "joints";
}

/** Parameters of a schema that hold a pose or joint target (for the 3D gizmo). */
export function targetParams(schema: JsonSchema): { name: string; kind: "pose" | "joints" }[] {
  const out: { name: string; kind: "pose" | "joints" }[] = [];
  for (const [name, p] of Object.entries(schema.properties ?? {})) {
    if (isPoseSchema(p, schema)) out.push({ name, kind: "pose" });
    else if (isJointsSchema(p, schema)) out.push({ name, kind: "joints" });
  }
  return out;
}

const DEG = 180 / Math.PI;

/** What a choice without a value shows. */
const NOT_SET = "— not set —";

function quatToRpy(q: number[]): [number, number, number] {
  const [w, x, y, z] = q;
  const roll = Math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  const sp = Math.max(-1, Math.min(1, 2 * (w * y - z * x)));
  const pitch = Math.asin(sp);
  const yaw = Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  return [roll, pitch, yaw];
}

function rpyToQuat(r: number, p: number, y: number): [number, number, number, number] {
  const cr = Math.cos(r / 2), sr = Math.sin(r / 2);
  const cp = Math.cos(p / 2), sp = Math.sin(p / 2);
  const cy = Math.cos(y / 2), sy = Math.sin(y / 2);
  return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy];
}

function round(v: number, d = 2): number {
  const f = 10 ** d;
  return Math.round(v * f) / f;
}

function NumberInput(props: { value: number | undefined; onChange: (v: number) => void; testid: string; step?: number; integer?: boolean; placeholder?: string }) {
  const [text, setText] = useState<string | null>(null);
  const shown = text ?? (props.value === undefined || props.value === null ? "" : String(props.value));
  return (
    <input
      type="number"
      data-testid={props.testid}
      step={props.step ?? (props.integer ? 1 : "any")}
      value={shown}
      placeholder={props.placeholder}
      onChange={(e) => {
        setText(e.target.value);
        const v = props.integer ? parseInt(e.target.value, 10) : parseFloat(e.target.value);
        if (!Number.isNaN(v)) props.onChange(v);
      }}
      onBlur={() => setText(null)}
    />
  );
}

export function PoseField(props: { value: Json | undefined; onChange: (v: Json) => void; testid: string; frames?: string[] }) {
  // An unset pose shows blank fields (not 0/0/0, which would look like a pose at the origin);
  // the first number typed makes it a pose, the others starting at 0.
  const unset = props.value === undefined || props.value === null;
  const v = (unset ? { position: [0, 0, 0], orientation: [1, 0, 0, 0] } : props.value) as { position: number[]; orientation: number[]; frame?: string };
  const pos = v.position ?? [0, 0, 0];
  const rpy = quatToRpy(v.orientation ?? [1, 0, 0, 0]);
  const frame = v.frame ?? "world";
  // The frame is kept as written: left out (the world) stays left out.
  const withFrame = (p: { position: number[]; orientation: number[] }) => (v.frame === undefined ? p : { ...p, frame: v.frame }) as Json;
  const setPos = (i: number, mm: number) => {
    const p = [...pos];
    p[i] = mm / 1000;
    props.onChange(withFrame({ position: p, orientation: v.orientation ?? [1, 0, 0, 0] }));
  };
  const setRot = (i: number, deg: number) => {
    const r = [...rpy];
    r[i] = deg / DEG;
    props.onChange(withFrame({ position: pos, orientation: rpyToQuat(r[0], r[1], r[2]) }));
  };
  const setFrame = (f: string) => {
    const p = { position: pos, orientation: v.orientation ?? [1, 0, 0, 0] };
    props.onChange((f === "world" && v.frame === undefined ? p : { ...p, frame: f }) as Json);
  };
  const frames = props.frames && props.frames.length ? props.frames : ["world"];
  return (
    <div className="pose" data-testid={props.testid}>
      <div className="row">
        <label title="Frame the values are given in: the world, or a named object of the cell (moving the object moves the pose with it)">
          in frame
          <select data-testid={`${props.testid}-frame`} value={frame} onChange={(e) => setFrame(e.target.value)}>
            {!frames.includes(frame) && <option value={frame}>{frame} (not in the cell)</option>}
            {frames.map((f) => (
              <option key={f} value={f}>
                {f}
              </option>
            ))}
          </select>
        </label>
      </div>
      <div className="row">
        {["x", "y", "z"].map((a, i) => (
          <label key={a}>
            {a} mm
            <NumberInput testid={`${props.testid}-${a}`} value={unset ? undefined : round(pos[i] * 1000, 1)} onChange={(n) => setPos(i, n)} />
          </label>
        ))}
      </div>
      <div className="row">
        {["roll", "pitch", "yaw"].map((a, i) => (
          <label key={a}>
            {a}°
            <NumberInput testid={`${props.testid}-${a}`} value={unset ? undefined : round(rpy[i] * DEG, 1)} onChange={(n) => setRot(i, n)} />
          </label>
        ))}
      </div>
    </div>
  );
}

type PoseMap = Record<string, Json>;
const DEFAULT_POSE: Json = { position: [0, 0, 0], orientation: [1, 0, 0, 0] };

/** A map object type → pose: one row per type (its name, then the pose, taught and checked for
 * reach as that type's), types added or removed. */
function PoseMapField(props: { value: PoseMap; onChange: (v: Json) => void; testid: string; path: string[]; ctx: Ctx; object: boolean }) {
  const { ctx } = props;
  const types = ctx.choices?.object_types;
  const frames = ctx.choices?.frames;
  const entries = Object.entries(props.value);
  const set = (rows: [string, Json][]) => props.onChange(Object.fromEntries(rows) as Json);
  const listId = `${props.testid}-types`;
  const unused = (types ?? []).find((t) => !(t in props.value));
  return (
    <div className="pose-map" data-testid={`${props.testid}-map`}>
      {entries.map(([k, v], i) => (
        <div className="pose-map-row" key={i}>
          <div className="row">
            <label>
              object type
              <input
                type="text"
                list={listId}
                data-testid={`${props.testid}-type-${i}`}
                value={k}
                onChange={(e) => set(entries.map(([kk, vv], j) => [j === i ? e.target.value : kk, vv]))}
              />
            </label>
            <button title="remove this object type" data-testid={`${props.testid}-remove-${i}`} onClick={() => set(entries.filter((_, j) => j !== i))}>
              ✕
            </button>
          </div>
          <PoseField value={v} frames={frames} testid={`${props.testid}-${i}`} onChange={(p) => set(entries.map(([kk, vv], j) => [kk, j === i ? p : vv]))} />
          {ctx.reach && <ReachBadge path={[...props.path, k]} value={v} ask={ctx.reach} testid={`${props.testid}-${i}`} />}
          {ctx.onTeach && (
            <div className="row">
              <button data-testid={`${props.testid}-${i}-teach`} onClick={() => ctx.onTeach?.("pose", [...props.path, k])}>
                {props.object ? `Teach (the ${k} under the tool)` : "Teach (robot's TCP)"}
              </button>
            </div>
          )}
        </div>
      ))}
      <div className="row">
        <button
          data-testid={`${props.testid}-add`}
          onClick={() => set([...entries, [unused ?? `type_${entries.length + 1}`, entries.length ? entries[entries.length - 1][1] : DEFAULT_POSE]])}
        >
          + object type
        </button>
        <button data-testid={`${props.testid}-single`} onClick={() => props.onChange(entries.length ? entries[0][1] : DEFAULT_POSE)}>
          one pose for all
        </button>
      </div>
      {types && (
        <datalist id={listId}>
          {types.map((t) => (
            <option key={t} value={t} />
          ))}
        </datalist>
      )}
    </div>
  );
}

export function JointsField(props: { value: Json | undefined; onChange: (v: Json) => void; testid: string; n?: number }) {
  const unset = !Array.isArray(props.value);
  const q = unset ? new Array(props.n ?? 6).fill(0) : (props.value as number[]);
  return (
    <div className="row wrap" data-testid={props.testid}>
      {q.map((v, i) => (
        <label key={i}>
          j{i + 1}°
          <NumberInput
            testid={`${props.testid}-${i}`}
            value={unset ? undefined : round(v * DEG, 1)}
            onChange={(d) => {
              const n = [...q];
              n[i] = d / DEG;
              props.onChange(n);
            }}
          />
        </label>
      ))}
    </div>
  );
}

function Field(props: { name: string; schema: JsonSchema; value: Json | undefined; onChange: (v: Json | undefined) => void; path: string[]; ctx: Ctx; required: boolean }) {
  const { ctx, path } = props;
  const { schema, nullable } = unwrapOptional(props.schema, ctx.root);
  const testid = `param-${path.join(".")}`;
  const help = schema.description ?? props.schema.description;
  const title = props.schema.title ?? (props.name.charAt(0).toUpperCase() + props.name.slice(1).replace(/_/g, " "));
  const value = props.value;
  // Unset and nothing fills it in: shown empty with a mark, never as a value that looks set.
  const hasDefault = schema.default !== undefined && schema.default !== null;
  const unset = (value === undefined || value === null) && !hasDefault;
  const needed = props.required && !nullable;
  let input: React.ReactNode;
  const poseValue = value === undefined || value === null || (typeof value === "object" && !Array.isArray(value) && "position" in value);
  const poseMap = !!schema["x-alternatives"] && !poseValue && typeof value === "object" && !Array.isArray(value);
  if (isPoseSchema(schema, ctx.root) && poseMap) {
    input = <PoseMapField value={value as PoseMap} onChange={props.onChange} testid={testid} path={path} ctx={ctx} object={hintOf(props.schema).pose === "object"} />;
  } else if (isPoseSchema(schema, ctx.root) && (poseValue || !schema["x-alternatives"])) {
    input = (
      <>
        <PoseField value={value} onChange={props.onChange} testid={testid} frames={ctx.choices?.frames} />
        {ctx.reach && <ReachBadge path={path} value={value} ask={ctx.reach} testid={testid} />}
        <div className="row">
          {ctx.onTeach && hintOf(props.schema).pose !== "offset" && (
            <button data-testid={`${testid}-teach`} onClick={() => ctx.onTeach?.("pose", path)}>
              {hintOf(props.schema).pose === "object" ? "Teach (the object under the tool)" : "Teach (robot's TCP)"}
            </button>
          )}
          {ctx.onFocusPose && <button data-testid={`${testid}-edit3d`} onClick={() => ctx.onFocusPose?.(path, "pose")}>Edit in 3D</button>}
          {Boolean(schema["x-alternatives"]) && (
            <button data-testid={`${testid}-per-type`} title="a different pose for each object type" onClick={() => props.onChange({ [ctx.choices?.object_types?.[0] ?? "type_1"]: value ?? DEFAULT_POSE } as Json)}>
              per object type
            </button>
          )}
        </div>
      </>
    );
  } else if (isJointsSchema(schema, ctx.root)) {
    input = (
      <>
        <JointsField value={value} onChange={props.onChange} testid={testid} n={schema.minItems} />
        {ctx.onTeach && <button data-testid={`${testid}-teach`} onClick={() => ctx.onTeach?.("joints", path)}>Teach (robot's joints)</button>}
      </>
    );
  } else if (schema.enum || schema.const !== undefined) {
    const opts = schema.enum ?? [schema.const as Json];
    input = (
      <select data-testid={testid} className={unset ? "unset" : ""} value={unset ? "" : JSON.stringify(value ?? schema.default ?? opts[0])} onChange={(e) => props.onChange(e.target.value === "" ? undefined : JSON.parse(e.target.value))}>
        {unset && <option value="">{NOT_SET}</option>}
        {opts.map((o) => (
          <option key={JSON.stringify(o)} value={JSON.stringify(o)}>
            {String(o)}
          </option>
        ))}
      </select>
    );
  } else if (schema.type === "boolean" && !hasDefault) {
    // No default: three states, "not set" among them (a checkbox would show it as false).
    const shown = value === true ? "true" : value === false ? "false" : "";
    input = (
      <select data-testid={testid} className={shown === "" ? "unset" : ""} value={shown} onChange={(e) => props.onChange(e.target.value === "" ? undefined : e.target.value === "true")}>
        <option value="">{NOT_SET}</option>
        <option value="true">true</option>
        <option value="false">false</option>
      </select>
    );
  } else if (schema.type === "boolean") {
    input = <input type="checkbox" data-testid={testid} checked={Boolean(value ?? schema.default)} onChange={(e) => props.onChange(e.target.checked)} />;
  } else if (schema.type === "number" || schema.type === "integer") {
    input = <NumberInput testid={testid} integer={schema.type === "integer"} placeholder={unset && needed ? "required" : undefined} value={(value ?? schema.default) as number | undefined} onChange={props.onChange} />;
  } else if (schema.type === "string") {
    const kind = hintOf(props.schema).choices;
    const options = kind ? ctx.choices?.[kind] : undefined;
    const listId = options ? `choices-${path.join("-")}` : undefined;
    input = (
      <>
        <input type="text" list={listId} data-testid={testid} value={(value ?? "") as string} placeholder={hasDefault ? String(schema.default) : needed ? "required" : ""} onChange={(e) => props.onChange(e.target.value)} />
        {options && (
          <datalist id={listId}>
            {options.map((o) => (
              <option key={o} value={o} />
            ))}
          </datalist>
        )}
      </>
    );
  } else if (schema.type === "object" && schema.properties) {
    const obj = (value && typeof value === "object" && !Array.isArray(value) ? value : {}) as Record<string, Json>;
    input = (
      <fieldset>
        {Object.entries(schema.properties).map(([k, s]) => (
          <Field
            key={k}
            name={k}
            schema={s}
            value={obj[k]}
            path={[...path, k]}
            ctx={ctx}
            required={(schema.required ?? []).includes(k)}
            onChange={(v) => {
              const n = { ...obj };
              if (v === undefined) delete n[k];
              else n[k] = v;
              props.onChange(n);
            }}
          />
        ))}
      </fieldset>
    );
  } else if (schema.type === "array" && schema.items && ["string", "number", "integer"].includes(String(resolve(schema.items, ctx.root).type))) {
    const it = resolve(schema.items, ctx.root).type;
    const arr = Array.isArray(value) ? value : [];
    input = (
      <input
        type="text"
        data-testid={testid}
        value={arr.join(", ")}
        placeholder="comma separated"
        onChange={(e) => {
          const parts = e.target.value.split(",").map((s) => s.trim()).filter((s) => s !== "");
          props.onChange(it === "string" ? parts : parts.map(Number));
        }}
      />
    );
  } else {
    input = <JsonText value={value} onChange={props.onChange} testid={testid} />;
  }
  return (
    <div className="field">
      <div className="field-head">
        <span className="field-name" title={help}>
          {title}
          {needed ? " *" : ""}
        </span>
        {unset && needed && (
          <span className="unset-mark" data-testid={`${testid}-unset`} title="This field has no value yet: the program cannot run until it is set">
            required · not set
          </span>
        )}
        {value !== undefined && !props.required && (
          <button className="link" title="use the default" onClick={() => props.onChange(undefined)}>
            reset
          </button>
        )}
      </div>
      {input}
      {help && <div className="help">{help}</div>}
    </div>
  );
}

function JsonText(props: { value: Json | undefined; onChange: (v: Json | undefined) => void; testid: string }) {
  const [text, setText] = useState<string | null>(null);
  const [bad, setBad] = useState(false);
  const shown = text ?? (props.value === undefined ? "" : JSON.stringify(props.value));
  return (
    <textarea
      data-testid={props.testid}
      className={bad ? "bad" : ""}
      value={shown}
      placeholder="JSON value"
      onChange={(e) => {
        setText(e.target.value);
        if (e.target.value.trim() === "") {
          setBad(false);
          props.onChange(undefined);
          return;
        }
        try {
          props.onChange(JSON.parse(e.target.value));
          setBad(false);
        } catch {
          setBad(true);
        }
      }}
      onBlur={() => setText(null)}
    />
  );
}

/** A target parameter whose value the run takes from a variable instead (e.g. `target_var`). */
export interface VariableTarget {
  param: string;
  variable: string;
  value: Json;
  /** The variable's new initial value. */
  onChange: (v: Json | undefined) => void;
}

export function ParamForm(props: {
  schema: JsonSchema;
  params: Record<string, Json>;
  /** The new parameters, and the (top-level) parameter that changed. */
  onChange: (p: Record<string, Json>, param: string) => void;
  onTeach?: Ctx["onTeach"];
  onFocusPose?: Ctx["onFocusPose"];
  reach?: Ctx["reach"];
  choices?: Ctx["choices"];
  /** Set when a target is given by a variable: that parameter shows and edits the variable. */
  variableTarget?: VariableTarget | null;
}) {
  const ctx: Ctx = { root: props.schema, onTeach: props.onTeach, onFocusPose: props.onFocusPose, reach: props.reach, choices: props.choices };
  const vt = props.variableTarget;
  const root = resolve(props.schema, props.schema);
  const entries = Object.entries(root.properties ?? {});
  if (entries.length === 0) return <div className="muted">This node has no parameters.</div>;
  return (
    <div className="form">
      {entries.map(([k, s]) =>
        vt && vt.param === k ? (
          <div key={k} className="var-target-field">
            <div className="var-target" data-testid={`param-${k}-via-var`}>
              The run takes this target from variable <b>{vt.variable}</b>: the pose below, Teach and the 3D gizmo edit that variable's initial value.
            </div>
            <Field name={k} schema={s} value={vt.value ?? undefined} path={[k]} ctx={ctx} required={false} onChange={vt.onChange} />
          </div>
        ) : (
          <Field
            key={k}
            name={k}
            schema={s}
            value={props.params[k]}
            path={[k]}
            ctx={ctx}
            required={(root.required ?? []).includes(k)}
            onChange={(v) => {
              const n = { ...props.params };
              if (v === undefined) delete n[k];
              else n[k] = v;
              props.onChange(n, k);
            }}
          />
        ),
      )}
    </div>
  );
}
