// The toolbar: open, name, save, new, import and export a program; edit; run and control runs.
import { useEffect, useRef, useState, type ReactNode } from "react";
import type { ProgramInfo, SceneInfo } from "../generated/api";
import { isGoing, type RunState } from "../state/run";

/** How the next Run goes. `speed`: simulated seconds per wall-clock second (1 real time, 0 as fast as possible). */
export interface RunOptions { scene: string; preplan: boolean; speed: number; seed: number }

/** The speeds the Run control offers (`speed` of POST /api/runs). */
export const SPEEDS: { speed: number; label: string; title: string }[] = [
  { speed: 0.5, label: "×0.5", title: "half as fast as the real robot" },
  { speed: 1, label: "×1", title: "real time: as fast as the real robot" },
  { speed: 2, label: "×2", title: "twice as fast as the real robot" },
  { speed: 5, label: "×5", title: "five times as fast as the real robot" },
  { speed: 0, label: "max", title: "as fast as the computer can: no waiting for the robot's moves" },
];

/**
 * Items under a button of the toolbar (a small menu; a press elsewhere closes it); with
 * `inlineFrom`, on a screen at least that wide (px) they sit in the row instead.
 */
function ToolbarGroup(props: { label: string; title: string; testid: string; inlineFrom?: 1700; children: ReactNode }) {
  const [open, setOpen] = useState(false);
  const ref = useRef<HTMLDivElement | null>(null);
  useEffect(() => {
    if (!open) return;
    const close = (e: PointerEvent) => {
      if (!ref.current?.contains(e.target as Node)) setOpen(false);
    };
    window.addEventListener("pointerdown", close, true);
    return () => window.removeEventListener("pointerdown", close, true);
  }, [open]);
  return (
    <div className={`toolbar-more ${props.inlineFrom ? `below-${props.inlineFrom}` : ""} ${open ? "open" : ""}`} ref={ref}>
      <button type="button" className="more-toggle" data-testid={props.testid} aria-expanded={open} onClick={() => setOpen((o) => !o)} title={props.title}>
        {props.label}
      </button>
      <div className="more-items">{props.children}</div>
    </div>
  );
}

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
  replaying: boolean;
  onReplay: () => void;
  historyShown: boolean;
  onHistory: () => void;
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
      {/* The revision is the way to the program's history: its saved versions, compared, restored. */}
      <button
        data-testid="history"
        className={`rev ${props.historyShown ? "active" : ""}`}
        disabled={!props.storedName}
        onClick={props.onHistory}
        title={props.storedName ? "History: the saved versions of this program (compare, restore)" : "Not saved yet: save the program to keep its versions"}
      >
        <span data-testid="revision" data-dirty={props.dirty ? "1" : "0"}>
          rev {props.revision}
          {props.dirty ? " •" : ""}
        </span>
      </button>
      <button data-testid="save" onClick={props.onSave} title="Save (Ctrl+S)">Save</button>
      <button data-testid="new" onClick={props.onNew}>New</button>
      <ToolbarGroup label="More…" title="Import, export, copy, paste, delete" testid="toolbar-more">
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
          <button data-testid="copy" onClick={props.onCopy} title="Copy (Ctrl+C)">Copy</button>
          <button data-testid="paste" onClick={props.onPaste} title="Paste (Ctrl+V)">Paste</button>
          <button data-testid="delete" onClick={props.onDelete} title="Delete the selected nodes (Del)">Delete</button>
      </ToolbarGroup>
      <span className="sep" />
      <button data-testid="undo" data-steps={props.undoSteps} disabled={!props.undoSteps} onClick={props.onUndo} title="Undo (Ctrl+Z)">↶</button>
      <button data-testid="redo" data-steps={props.redoSteps} disabled={!props.redoSteps} onClick={props.onRedo} title="Redo (Ctrl+Shift+Z)">↷</button>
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
      <select
        data-testid="run-speed"
        value={String(options.speed)}
        onChange={(e) => props.onOptions({ ...options, speed: parseFloat(e.target.value) })}
        title={`Speed of the simulated robot: ${SPEEDS.find((s) => s.speed === options.speed)?.title ?? `×${options.speed}`}`}
      >
        {/* A speed set elsewhere (a run attached to) that the list does not have. */}
        {!SPEEDS.some((s) => s.speed === options.speed) && <option value={String(options.speed)}>×{options.speed}</option>}
        {SPEEDS.map((s) => (
          <option key={s.speed} value={String(s.speed)} title={s.title}>{s.label}</option>
        ))}
      </select>
      <ToolbarGroup label="Options…" title={`Run options: pre-planning ${options.preplan ? "on" : "off"}, seed ${options.seed}`} testid="run-options" inlineFrom={1700}>
        <label title="Plan the next plan-routine while the robot moves">
          <input type="checkbox" data-testid="preplan" checked={options.preplan} onChange={(e) => props.onOptions({ ...options, preplan: e.target.checked })} /> pre-plan
        </label>
        <label title="Seed of the run's scene (part poses, noise, faults)">
          seed <input type="number" className="short" min={0} step={1} value={options.seed} data-testid="run-seed" onChange={(e) => props.onOptions({ ...options, seed: Math.max(0, Math.round(parseFloat(e.target.value) || 0)) })} />
        </label>
      </ToolbarGroup>
      <button data-testid="run" className="primary" disabled={going} onClick={props.onRun}>▶ Run</button>
      {/* Words, not media glyphs: the fonts of a plain Linux desktop draw ⏵ as an empty box. */}
      <button data-testid="pause" disabled={run.status !== "running"} onClick={() => props.onControl("pause")} title="Pause before the next node">Pause</button>
      <button data-testid="resume" disabled={run.status !== "paused"} onClick={() => props.onControl("resume")} title="Go on to the next breakpoint or the end">Resume</button>
      <button data-testid="step" disabled={!going} onClick={() => props.onControl("step")} title="Run one node, then pause">Step</button>
      <button data-testid="stop" disabled={!going || !run.id} onClick={() => props.onControl("stop")}>■ Stop</button>
      <span className={`status status-${run.status}`} data-testid="run-status">{run.status}</span>
      <button data-testid="replay" className={props.replaying ? "active" : ""} onClick={props.onReplay} title="The server's runs: show a going one in the editor, replay an ended one with a time slider, or compare two">Runs</button>
      <button data-testid="validate" className={props.validating ? "active" : ""} onClick={props.onValidate} title="Validate the program over many randomised runs (a campaign)">Validate</button>
    </header>
  );
}
