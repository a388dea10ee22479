// The Validate panel: a campaign for the open program (docs/campaigns.md) — its variation as
// a form, or the shipped campaign of the program — started on the server and followed live:
// progress, success rate, failures by node and reason, each failed run opened in the editor.
import { useCallback, useEffect, useReducer, useState } from "react";
import { api, ApiError } from "../api";
import type { Campaign, CampaignFile, Dist, FaultVariation, Json, PartsVariation, SceneInfo, Variation } from "../generated/api";
import { campaignGoing, campaignReducer, idleCampaign, type FailedRun } from "../state/campaign";
import { useCampaign } from "../hooks/useCampaign";

/** A failed run to open in the editor: its program, scene and seed, and where it failed. */
export interface OpenedRun {
  campaignId: string;
  index: number;
  program: string;
  scene: string | null;
  seed: number;
  preplan: boolean;
  code: string;
  routine: string | null;
  node: string | null;
  message: string;
}

type DistKind = "none" | "fixed" | "uniform" | "int" | "choice";
const kindOf = (d: Dist | null | undefined): DistKind =>
  !d ? "none" : d.fixed != null ? "fixed" : d.uniform ? "uniform" : d.int ? "int" : d.choice ? "choice" : "none";

/** A campaign over the open program with nothing varied but the scene seed. */
export function defaultCampaign(program: string, cell: string): Campaign {
  return {
    name: `${program}_check`.slice(0, 64),
    program,
    cell,
    scene: null,
    runs: 20,
    seed: 0,
    run: { time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300 },
    vary: { parts: [], faults: [] },
    expect: { success: "all_placed", min_success_rate: 0.95, statement: "" },
  };
}

const num = (v: string, fallback = 0) => {
  const x = parseFloat(v);
  return Number.isFinite(x) ? x : fallback;
};

/** One distribution: none, a fixed value, a range (uniform or whole numbers) or a choice. */
function DistField(props: { label: string; title?: string; value: Dist | null | undefined; optional?: boolean; testid: string; onChange: (d: Dist | null) => void }) {
  const { value, onChange } = props;
  const kind = kindOf(value);
  const setKind = (k: DistKind) => {
    const [lo, hi] = value?.uniform ?? value?.int ?? [value?.fixed ?? 0, value?.fixed ?? 0];
    if (k === "none") onChange(null);
    else if (k === "fixed") onChange({ fixed: lo });
    else if (k === "uniform") onChange({ uniform: [lo, hi] });
    else if (k === "int") onChange({ int: [Math.round(lo), Math.round(hi)] });
    else onChange({ choice: [lo] });
  };
  const kinds: DistKind[] = [...(props.optional === false ? [] : (["none"] as DistKind[])), "fixed", "uniform", "int", "choice"];
  return (
    <label className="validate-dist" data-testid={props.testid} data-kind={kind} title={props.title}>
      <span className="validate-label">{props.label}</span>
      <select data-testid={`${props.testid}-kind`} value={kind} onChange={(e) => setKind(e.target.value as DistKind)}>
        {kinds.map((k) => (
          <option key={k} value={k}>{k === "none" ? "—" : k === "int" ? "whole" : k}</option>
        ))}
      </select>
      {kind === "fixed" && <input type="number" step="any" data-testid={`${props.testid}-value`} value={value?.fixed ?? 0} onChange={(e) => onChange({ fixed: num(e.target.value) })} />}
      {(kind === "uniform" || kind === "int") && (
        <>
          <input type="number" step={kind === "int" ? 1 : "any"} data-testid={`${props.testid}-low`} value={(value?.uniform ?? value?.int)?.[0] ?? 0} onChange={(e) => {
            const r = value?.uniform ?? value?.int ?? [0, 0];
            onChange(kind === "int" ? { int: [Math.round(num(e.target.value)), r[1]] } : { uniform: [num(e.target.value), r[1]] });
          }} />
          <span>…</span>
          <input type="number" step={kind === "int" ? 1 : "any"} data-testid={`${props.testid}-high`} value={(value?.uniform ?? value?.int)?.[1] ?? 0} onChange={(e) => {
            const r = value?.uniform ?? value?.int ?? [0, 0];
            onChange(kind === "int" ? { int: [r[0], Math.round(num(e.target.value))] } : { uniform: [r[0], num(e.target.value)] });
          }} />
        </>
      )}
      {kind === "choice" && (
        <input data-testid={`${props.testid}-choices`} title="Values separated by commas" defaultValue={(value?.choice ?? []).join(", ")} onBlur={(e) => {
          const c = e.target.value.split(",").map((x) => parseFloat(x)).filter(Number.isFinite);
          onChange({ choice: c.length ? c : [0] });
        }} />
      )}
    </label>
  );
}

/** The variation of a campaign, field by field (docs/campaigns.md, `Variation`). */
function VariationForm(props: { vary: Variation; onChange: (v: Variation) => void }) {
  const { vary, onChange } = props;
  const set = <K extends keyof Variation>(k: K, v: Variation[K]) => onChange({ ...vary, [k]: v });
  const parts = vary.parts ?? [];
  const faults = vary.faults ?? [];
  const setPart = (i: number, p: PartsVariation) => set("parts", parts.map((x, j) => (j === i ? p : x)));
  const setFault = (i: number, f: FaultVariation) => set("faults", faults.map((x, j) => (j === i ? f : x)));
  const scalar: [keyof Variation, string, string][] = [
    ["pose_noise_position", "pose noise (m)", "Perception pose noise: standard deviation of each position coordinate, metres"],
    ["pose_noise_angle", "pose noise (rad)", "Perception pose noise: standard deviation of the rotation error, radians"],
    ["miss_probability", "miss probability", "Probability that the camera misses an object it sees"],
    ["false_detection_rate", "false detections", "Mean false detections per image"],
    ["slip_probability", "slip probability", "Probability that a gripped part is lost during the first motion after the grip"],
    ["robot_speed", "robot speed", "Speed override of the robot controller, in (0, 1]"],
  ];
  return (
    <fieldset className="validate-vary" data-testid="validate-vary">
      <legend>Variation</legend>
      {scalar.map(([k, label, title]) => (
        <DistField key={k} label={label} title={title} testid={`vary-${k}`} value={vary[k] as Dist | null | undefined} onChange={(d) => set(k, d as never)} />
      ))}
      {parts.map((p, i) => (
        <div className="validate-group" key={`p${i}`} data-testid={`vary-parts-${i}`}>
          <div className="validate-row">
            <b>parts of spawn</b>
            <input type="number" min={0} className="short" data-testid={`vary-parts-${i}-spawn`} value={p.spawn ?? 0} onChange={(e) => setPart(i, { ...p, spawn: Math.max(0, Math.round(num(e.target.value))) })} />
            <button className="link" data-testid={`vary-parts-${i}-remove`} onClick={() => set("parts", parts.filter((_, j) => j !== i))}>remove</button>
          </div>
          {(["count", "leaning", "margin", "layers", "repeat"] as const).map((k) => (
            <DistField key={k} label={k === "margin" ? "margin (m)" : k} testid={`vary-parts-${i}-${k}`} value={p[k]} onChange={(d) => setPart(i, { ...p, [k]: d })} />
          ))}
        </div>
      ))}
      {faults.map((f, i) => (
        <div className="validate-group" key={`f${i}`} data-testid={`vary-faults-${i}`}>
          <div className="validate-row">
            <b>fault of</b>
            <input className="short-text" placeholder="service" data-testid={`vary-faults-${i}-service`} value={f.service} onChange={(e) => setFault(i, { ...f, service: e.target.value })} />
            <input className="short-text" placeholder="any method" data-testid={`vary-faults-${i}-method`} value={f.method ?? ""} onChange={(e) => setFault(i, { ...f, method: e.target.value || null })} />
            <button className="link" data-testid={`vary-faults-${i}-remove`} onClick={() => set("faults", faults.filter((_, j) => j !== i))}>remove</button>
          </div>
          <DistField label="error probability" optional={false} testid={`vary-faults-${i}-error`} value={f.error_probability} onChange={(d) => setFault(i, { ...f, error_probability: d ?? { fixed: 0 } })} />
          <DistField label="timeout probability" optional={false} testid={`vary-faults-${i}-timeout`} value={f.timeout_probability} onChange={(d) => setFault(i, { ...f, timeout_probability: d ?? { fixed: 0 } })} />
        </div>
      ))}
      <div className="validate-row">
        <button data-testid="vary-add-parts" onClick={() => set("parts", [...parts, { spawn: parts.length, count: { int: [1, 5] } }])}>+ parts</button>
        <button data-testid="vary-add-fault" onClick={() => set("faults", [...faults, { service: "camera", method: null, error_probability: { fixed: 0.05 }, timeout_probability: { fixed: 0 } }])}>+ fault</button>
      </div>
    </fieldset>
  );
}

const pct = (x: number) => `${(100 * x).toFixed(1)} %`;
const secs = (s: number | null) => (s == null ? "—" : s < 90 ? `${Math.round(s)} s` : `${Math.round(s / 60)} min`);

export function ValidatePanel(props: {
  shown: boolean;
  /** The open program's stored name (a campaign runs the stored program). */
  program: string | null;
  cell: string;
  dirty: boolean;
  scenes: SceneInfo[];
  onClose: () => void;
  onOpenRun: (run: OpenedRun) => void;
  onRefused?: (why: string) => void;
}) {
  const { program, cell } = props;
  const [state, dispatch] = useReducer(campaignReducer, undefined, idleCampaign);
  const [source, setSource] = useState<"form" | "shipped">("form");
  const [doc, setDoc] = useState<Campaign>(() => defaultCampaign(program ?? "untitled", cell));
  const [error, setError] = useState<string | null>(null);
  const [stopping, setStopping] = useState(false);
  const [files, setFiles] = useState<CampaignFile[]>([]);
  useCampaign(state.id, dispatch, props.onRefused);

  // The campaign files of the server that run the open program (shipped, the workspace's).
  useEffect(() => {
    let cancelled = false;
    api
      .campaignFiles()
      .then((l) => !cancelled && setFiles(l.filter((f) => !f.error && f.program === program)))
      .catch(() => undefined);
    return () => {
      cancelled = true;
    };
  }, [program]);
  const shippedName = files.find((f) => f.name === program)?.name ?? files[0]?.name ?? program;
  /** Load a campaign file into the form, to change its variation before starting it. */
  const editFile = async (name: string | null | undefined) => {
    if (!name) return;
    setError(null);
    try {
      const loaded = await api.campaignFile(name);
      setDoc(loaded);
      setSource("form");
    } catch (e) {
      setError(`cannot load campaign ${name}: ${(e as Error).message}`);
    }
  };

  // Another program opened: the form follows it (its variation starts afresh).
  useEffect(() => {
    if (program) setDoc((d) => (d.program === program ? d : defaultCampaign(program, cell)));
  }, [program, cell]);

  // After a reload: a campaign going on the server is followed again.
  useEffect(() => {
    let cancelled = false;
    api
      .campaigns()
      .then((l) => {
        const going = l.campaigns.find((c) => campaignGoing(c.status));
        if (!cancelled && going) dispatch({ type: "started", info: going });
      })
      .catch(() => undefined);
    return () => {
      cancelled = true;
    };
  }, []);

  const going = campaignGoing(state.status);
  const start = useCallback(async () => {
    if (!program) return;
    setError(null);
    dispatch({ type: "starting" });
    try {
      const req = source === "shipped" ? { campaign_name: shippedName, runs: doc.runs } : { campaign: { ...doc, program } as unknown as Record<string, Json> };
      dispatch({ type: "started", info: await api.startCampaign(req) });
    } catch (e) {
      dispatch({ type: "start_failed", message: (e as ApiError).message });
    }
  }, [program, source, doc, shippedName]);
  const stop = async () => {
    if (!state.id || stopping) return;
    setStopping(true);
    try {
      dispatch({ type: "info", info: await api.stopCampaign(state.id) });
    } catch (e) {
      setError((e as Error).message);
    } finally {
      setStopping(false);
    }
  };
  const open = async (f: FailedRun) => {
    if (!state.id) return;
    setError(null);
    try {
      const r = await api.campaignRun(state.id, f.index);
      const body = r.replay_request as Record<string, Json>;
      // A run that finished with parts left failed at the node of its last failed plan.
      const last = (r.record.last_plan_failure ?? null) as Record<string, Json> | null;
      props.onOpenRun({
        campaignId: state.id,
        index: f.index,
        program: String(body.program_name ?? state.program),
        scene: r.scene_name ?? f.sceneName,
        seed: Number(body.seed ?? f.seed),
        preplan: Boolean(body.preplan),
        code: f.code,
        routine: f.routine ?? (typeof last?.routine === "string" ? last.routine : null),
        node: f.node ?? (typeof last?.node === "string" ? last.node : null),
        message: f.message,
      });
    } catch (e) {
      setError(`cannot open run ${f.index}: ${(e as Error).message}`);
    }
  };

  const sceneChoices = props.scenes.filter((s) => s.cells?.includes(cell) && !s.error && !/^c[0-9a-f]+-run-\d+$/.test(s.name));
  const success = state.report?.success as { rate?: number; ci95?: [number, number] } | undefined;
  const total = state.total || 1;
  return (
    <section className="validate" data-testid="validate-panel" hidden={!props.shown} data-status={state.status}>
      <header className="validate-head">
        <b>Validate</b>
        <span className="muted">{program ? `program ${program} on ${cell}` : "save the program to validate it"}</span>
        <button className="link validate-close" data-testid="validate-close" onClick={props.onClose} title="Hide the panel (a campaign goes on)">✕</button>
      </header>
      <div className="validate-body">
        {props.dirty && program && <div className="message info">The campaign runs the saved program: save your edits first.</div>}
        <div className="validate-row">
          <label>
            campaign{" "}
            <select data-testid="validate-source" value={source} onChange={(e) => setSource(e.target.value as "form" | "shipped")} disabled={going}>
              <option value="form">variation below</option>
              <option value="shipped">shipped campaign «{shippedName ?? "?"}»</option>
            </select>
          </label>
          {source === "shipped" && (
            <button data-testid="validate-edit-file" disabled={going || !files.length} title="Load the campaign file's variation into the form, to change it before starting" onClick={() => void editFile(shippedName)}>
              Edit as a form
            </button>
          )}
        </div>
        <fieldset disabled={going} className="validate-form">
          <div className="validate-row">
            {source === "form" && (
              <label>
                name <input data-testid="validate-name" className="short-text" value={doc.name} onChange={(e) => setDoc({ ...doc, name: e.target.value })} />
              </label>
            )}
            <label title="Number of runs">
              runs <input type="number" min={1} className="short" data-testid="validate-runs" value={doc.runs ?? 20} onChange={(e) => setDoc({ ...doc, runs: Math.max(1, Math.round(num(e.target.value, 1))) })} />
            </label>
            {source === "form" && (
              <label title="Campaign seed: run i's variation comes from (seed, i) alone">
                seed <input type="number" min={0} className="short" data-testid="validate-seed" value={doc.seed ?? 0} onChange={(e) => setDoc({ ...doc, seed: Math.max(0, Math.round(num(e.target.value))) })} />
              </label>
            )}
          </div>
          {source === "form" && (
            <>
              <div className="validate-row">
                <label>
                  base scene{" "}
                  <select data-testid="validate-scene" value={doc.scene ?? ""} onChange={(e) => setDoc({ ...doc, scene: e.target.value || null })}>
                    <option value="">the cell's default</option>
                    {sceneChoices.map((s) => (
                      <option key={s.name} value={s.name}>{s.name}</option>
                    ))}
                  </select>
                </label>
                <label title="Wall seconds per simulated second (0: as fast as possible)">
                  time scale <input type="number" min={0} step={0.25} className="short" data-testid="validate-time-scale" value={doc.run?.time_scale ?? 0} onChange={(e) => setDoc({ ...doc, run: { ...doc.run, time_scale: Math.max(0, num(e.target.value)) } })} />
                </label>
                <label>
                  <input type="checkbox" data-testid="validate-preplan" checked={!!doc.run?.preplan} onChange={(e) => setDoc({ ...doc, run: { ...doc.run, preplan: e.target.checked } })} /> pre-plan
                </label>
              </div>
              <div className="validate-row">
                <label title="When a run counts as a success">
                  success{" "}
                  <select data-testid="validate-success" value={doc.expect?.success ?? "all_placed"} onChange={(e) => setDoc({ ...doc, expect: { ...doc.expect, success: e.target.value as "finished" | "all_placed" } })}>
                    <option value="all_placed">every part placed</option>
                    <option value="finished">program finished</option>
                  </select>
                </label>
                <label title="The lower end of the 95 % interval of the success rate must reach this">
                  expect ≥ <input type="number" min={0} max={1} step={0.01} className="short" data-testid="validate-min-rate" value={doc.expect?.min_success_rate ?? 0.95} onChange={(e) => setDoc({ ...doc, expect: { ...doc.expect, min_success_rate: Math.min(1, Math.max(0, num(e.target.value))) } })} />
                </label>
              </div>
              <VariationForm vary={doc.vary ?? {}} onChange={(vary) => setDoc({ ...doc, vary })} />
            </>
          )}
        </fieldset>
        <div className="validate-row">
          <button className="primary" data-testid="validate-start" disabled={!program || going} onClick={() => void start()}>▶ Start</button>
          <button data-testid="validate-stop" disabled={!going || !state.id || stopping} onClick={() => void stop()}>■ Stop</button>
          <span className={`status status-${state.status}`} data-testid="validate-status">{state.status}</span>
          {state.id && state.report && (
            <a data-testid="validate-report" href={`api/campaigns/${state.id}/report.html`} target="_blank" rel="noreferrer">report</a>
          )}
        </div>
        {(state.error || error) && <div className="error" data-testid="validate-error">{state.error ?? error}</div>}
        {state.id && (
          <div className="validate-progress" data-testid="validate-progress" data-done={state.done} data-total={state.total}>
            <progress max={total} value={state.done} />
            <span>
              {state.done} / {state.total} runs · {state.succeeded} succeeded
              {state.done ? ` (${pct(state.succeeded / state.done)})` : ""} · {state.failed} failed · ETA {going ? secs(state.etaS) : "—"}
            </span>
          </div>
        )}
        {success?.ci95 && (
          <div className="validate-rate" data-testid="validate-rate">
            success {pct(success.rate ?? 0)} (95 % interval {pct(success.ci95[0])} – {pct(success.ci95[1])})
          </div>
        )}
        {state.headline && <div className="muted" data-testid="validate-headline">{state.headline}</div>}
        {state.groups.length > 0 && (
          <table className="validate-groups" data-testid="validate-groups">
            <thead>
              <tr><th>node</th><th>reason</th><th>runs</th></tr>
            </thead>
            <tbody>
              {state.groups.map((g) => (
                <tr key={`${g.where}|${g.code}`} data-testid="validate-group" data-node={g.where} data-code={g.code}>
                  <td>{g.where}</td><td>{g.code}</td><td>{g.count}</td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
        {state.failures.length > 0 && (
          <ul className="validate-failures" data-testid="validate-failures">
            {state.failures.map((f) => (
              <li key={f.index} data-testid="validate-failure" data-index={f.index} data-seed={f.seed} data-node={f.node ?? ""} data-routine={f.routine ?? ""}>
                <button data-testid="validate-open" disabled={!f.sceneName} title={f.sceneName ? "Open the program with this run's scene and seed" : "The run's scene was not kept"} onClick={() => void open(f)}>Open</button>{" "}
                run {f.index} <span className="muted">seed {f.seed}</span> <b>{f.code}</b> {f.routine || f.node ? `${[f.routine, f.node].filter(Boolean).join("/")}: ` : ""}
                <span title={f.replay ?? undefined}>{f.message}</span>
              </li>
            ))}
          </ul>
        )}
      </div>
    </section>
  );
}
