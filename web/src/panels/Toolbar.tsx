// The toolbar: open, name, save, new, import and export a program; edit; run and control runs.
import type { ProgramInfo, SceneInfo } from "../generated/api";
import { isGoing, type RunState } from "../state/run";

export interface RunOptions { scene: string; preplan: boolean; timeScale: number; seed: number }

export function Toolbar(props: {
  programs: ProgramInfo[];
  storedName: string | null;
  name: string;
  revision: number;
  dirty: boolean;
  undoSteps: number;
  redoSteps: number;
  cell: string;
  scenes: SceneInfo[];
  scenesLoaded: boolean;
  options: RunOptions;
  run: RunState;
  onOptions: (o: RunOptions) => void;
  onName: (name: string) => void;
  onOpen: (name: string) => void;
  onSave: () => void;
  onNew: () => void;
  onImport: (f: File) => void;
  onExport: () => void;
  onUndo: () => void;
  onRedo: () => void;
  onCopy: () => void;
  onPaste: () => void;
  onDelete: () => void;
  onFit: () => void;
  onLayout: () => void;
  onRun: () => void;
  onControl: (a: "stop" | "pause" | "resume" | "step") => void;
  validating: boolean;
  onValidate: () => void;
}) {
  const { run, options } = props;
  const going = isGoing(run.status);
  const sceneChoices = props.scenes.filter((s) => s.cells?.includes(props.cell) && !s.error);
  return (
    <header className="toolbar">
      <span className="brand">KiloBot IDE</span>
      <select data-testid="program-select" value={props.storedName ?? ""} onChange={(e) => e.target.value && props.onOpen(e.target.value)}>
        <option value="">— open a program —</option>
        {props.programs.map((p) => (
          <option key={p.name} value={p.name}>
            {p.name}
          </option>
        ))}
      </select>
      <input data-testid="program-name" className="name" value={props.name} onChange={(e) => props.onName(e.target.value)} title="Program name (saving under a new name makes a copy)" />
      <span className="muted" data-testid="revision" data-dirty={props.dirty ? "1" : "0"}>
        rev {props.revision}
        {props.dirty ? " •" : ""}
      </span>
      <button data-testid="save" onClick={props.onSave} title="Save (Ctrl+S)">Save</button>
      <button data-testid="new" onClick={props.onNew}>New</button>
      <label className="button">
        Import
        <input
          type="file"
          accept=".json,application/json"
          data-testid="import"
          hidden
          onChange={(e) => {
            const f = e.target.files?.[0];
            e.target.value = "";
            if (f) props.onImport(f);
          }}
        />
      </label>
      <button data-testid="export" onClick={props.onExport}>Export</button>
      <span className="sep" />
      <button data-testid="undo" data-steps={props.undoSteps} disabled={!props.undoSteps} onClick={props.onUndo} title="Undo (Ctrl+Z)">↶</button>
      <button data-testid="redo" data-steps={props.redoSteps} disabled={!props.redoSteps} onClick={props.onRedo} title="Redo (Ctrl+Shift+Z)">↷</button>
      <button onClick={props.onCopy} title="Copy (Ctrl+C)">Copy</button>
      <button onClick={props.onPaste} title="Paste (Ctrl+V)">Paste</button>
      <button data-testid="delete" onClick={props.onDelete} title="Delete (Del)">Delete</button>
      <button data-testid="fit" onClick={props.onFit} title="Show the routine (F); a long one is shown from its top at a readable zoom">Fit</button>
      <button data-testid="layout" onClick={props.onLayout} title="Arrange the routine's nodes top to bottom (L); undo restores them">Layout</button>
      <span className="sep" />
      <select data-testid="scene-select" data-loaded={props.scenesLoaded ? "1" : "0"} value={options.scene} onChange={(e) => props.onOptions({ ...options, scene: e.target.value })} title="Scene simulated by the run">
        <option value="">default scene</option>
        {/* A scene chosen before the list knew it (a campaign run's, written since). */}
        {options.scene && !sceneChoices.some((s) => s.name === options.scene) && <option value={options.scene}>{options.scene}</option>}
        {sceneChoices.map((s) => (
            <option key={s.name} value={s.name} title={`${s.description} (${s.source})`}>
              {s.name}
              {s.source === "shipped" ? "" : ` · ${s.source}`}
            </option>
          ))}
      </select>
      <label title="Plan the next plan-routine while the robot moves">
        <input type="checkbox" data-testid="preplan" checked={options.preplan} onChange={(e) => props.onOptions({ ...options, preplan: e.target.checked })} /> pre-plan
      </label>
      <label title="Time factor of the simulation: 1 real time, 0.5 twice as fast, 0 as fast as possible">
        ×<input type="number" className="short" min={0} step={0.25} value={options.timeScale} data-testid="time-scale" onChange={(e) => props.onOptions({ ...options, timeScale: Math.max(0, parseFloat(e.target.value) || 0) })} />
      </label>
      <label title="Seed of the run's scene (part poses, noise, faults)">
        seed <input type="number" className="short" min={0} step={1} value={options.seed} data-testid="run-seed" onChange={(e) => props.onOptions({ ...options, seed: Math.max(0, Math.round(parseFloat(e.target.value) || 0)) })} />
      </label>
      <button data-testid="run" className="primary" disabled={going} onClick={props.onRun}>▶ Run</button>
      {/* Words, not media glyphs: the fonts of a plain Linux desktop draw ⏵ as an empty box. */}
      <button data-testid="pause" disabled={run.status !== "running"} onClick={() => props.onControl("pause")} title="Pause before the next node">Pause</button>
      <button data-testid="resume" disabled={run.status !== "paused"} onClick={() => props.onControl("resume")} title="Go on to the next breakpoint or the end">Resume</button>
      <button data-testid="step" disabled={!going} onClick={() => props.onControl("step")} title="Run one node, then pause">Step</button>
      <button data-testid="stop" disabled={!going || !run.id} onClick={() => props.onControl("stop")}>■ Stop</button>
      <span className={`status status-${run.status}`} data-testid="run-status">{run.status}</span>
      <button data-testid="validate" className={props.validating ? "active" : ""} onClick={props.onValidate} title="Validate the program over many randomised runs (a campaign)">Validate</button>
    </header>
  );
}
