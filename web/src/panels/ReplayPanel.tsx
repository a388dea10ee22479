// The Runs panel: the server's runs, going and ended. A going run is shown in the editor (it
// attaches to it, as a reload does); an ended one (or a record file) is replayed with a time
// slider — the canvas highlight, variables, timeline and 3D view follow it — and two ended
// runs are compared step by step (CompareRuns).
import { useEffect, useState } from "react";
import { api, recordUrl } from "../api";
import type { RunRecord, RunSummary } from "../generated/api";
import type { ReplayControls } from "../hooks/useReplay";
import { hasEnded, isGoing, type RunStatus } from "../state/run";
import { CompareRuns } from "./CompareRuns";

const clock = (at: number | null | undefined) => (at ? new Date(at * 1000).toLocaleTimeString() : "");
/** How often the list is read again while the panel is open (ms): runs start and end. */
const LIST_EVERY_MS = 2000;

export function ReplayPanel(props: {
  shown: boolean;
  onClose: () => void;
  controls: ReplayControls;
  /** Changes when the list of runs may have changed (a run ended). */
  refresh: unknown;
  /** Name of the program open in the editor. */
  programName: string;
  labelOf: (routine: string, node: string) => string;
  onOpenProgram: (record: RunRecord) => void;
  /** Show a going run in the editor (its program opened, the editor attached to the run). */
  onShowRun: (run: RunSummary) => void;
}) {
  const { controls: c, shown } = props;
  const [runs, setRuns] = useState<RunSummary[]>([]);
  const [listError, setListError] = useState<string | null>(null);
  const [pair, setPair] = useState<{ a: string | null; b: string | null }>({ a: null, b: null });
  const [listOpen, setListOpen] = useState(true);

  useEffect(() => {
    if (!shown) return;
    let gone = false;
    const read = () =>
      api
        .runs()
        .then((l) => {
          if (gone) return;
          // Going runs first, then the ended ones, newest first (the server's order).
          const going = l.runs.filter((r) => isGoing(r.status as RunStatus));
          setRuns([...going, ...l.runs.filter((r) => hasEnded(r.status as RunStatus))]);
          setListError(null);
        })
        .catch((e: Error) => !gone && setListError(e.message));
    void read();
    const every = setInterval(() => void read(), LIST_EVERY_MS);
    return () => {
      gone = true;
      clearInterval(every);
    };
  }, [shown, props.refresh]);
  const goingCount = runs.filter((r) => isGoing(r.status as RunStatus)).length;

  const rp = c.replay;
  const record = rp?.record;
  const fromServer = c.source?.startsWith("run ") ?? false;
  const step = rp ? Math.max(rp.duration / 1000, 0.001) : 0.01;
  return (
    <section className="replay" data-testid="replay-panel" hidden={!shown} data-replaying={rp ? "1" : "0"}>
      <header className="replay-head">
        <b>Runs</b>
        {record ? (
          <span className="muted" data-testid="replay-source">
            {record.program_name} · {c.source} · {record.status}
            {record.scene ? ` · scene ${record.scene}` : ""}
            {record.seed !== null && record.seed !== undefined ? ` · seed ${record.seed}` : ""}
            {record.revision ? ` · rev ${record.revision}` : record.digest ? ` · unsaved edits (${record.digest.slice(0, 8)})` : ""}
          </span>
        ) : (
          <span className="muted">show a going run, replay an ended one, or open a record file</span>
        )}
        <button className="link replay-close" data-testid="replay-hide" onClick={props.onClose} title="Hide the panel (the replay ends: the canvas shows the live run again)">✕</button>
      </header>
      {rp && (
        <div className="replay-bar">
          <button data-testid="replay-play" onClick={c.playing ? c.pause : c.play} title="Play the run as it went, or pause">{c.playing ? "Pause" : "Play"}</button>
          <input
            type="range"
            data-testid="replay-slider"
            className="replay-slider"
            min={0}
            max={rp.duration}
            step={step}
            value={c.t}
            onChange={(e) => c.seek(parseFloat(e.target.value))}
            aria-label="time in the run"
          />
          <span className="replay-time" data-testid="replay-time" data-t={String(c.t)}>
            {c.t.toFixed(2)} s / {rp.duration.toFixed(2)} s
          </span>
          {fromServer && (
            <a className="button" data-testid="replay-export" href={recordUrl(record!.run_id)} download={`run-${record!.run_id}.json`} title="Save the record as one JSON file">
              Export
            </a>
          )}
          <button data-testid="replay-close" onClick={c.close} title="End the replay: the canvas shows the live run again">End replay</button>
        </div>
      )}
      {rp && record && record.program_name !== props.programName && (
        <div className="message info">
          This record is of program {record.program_name}; the canvas shows {props.programName}.{" "}
          {record.program && (
            <button data-testid="replay-open-program" onClick={() => props.onOpenProgram(record)}>Open its program</button>
          )}
        </div>
      )}
      {c.viewProblem && <div className="muted" data-testid="replay-view-problem">{c.viewProblem}</div>}
      <div className="replay-body">
        <div className="replay-row">
          <button className="link" data-testid="replay-list-toggle" aria-expanded={listOpen} onClick={() => setListOpen((o) => !o)}>
            {listOpen ? "▾" : "▸"} runs ({goingCount} going, {runs.length - goingCount} ended)
          </button>
          <label className="button" title="Replay a record file (exported from this or another server)">
            Open record file
            <input
              type="file"
              accept=".json,application/json"
              data-testid="replay-file"
              hidden
              onChange={(e) => {
                const f = e.target.files?.[0];
                e.target.value = "";
                if (f) void c.openFile(f);
              }}
            />
          </label>
        </div>
        {listError && <div className="message error">cannot list runs: {listError}</div>}
        {listOpen && (
          <table className="replay-runs" data-testid="replay-runs">
            <thead>
              <tr>
                <th>program</th>
                <th>run</th>
                <th>status</th>
                <th>started</th>
                <th>steps</th>
                <th />
                <th title="Compare: run A">A</th>
                <th title="Compare: run B">B</th>
              </tr>
            </thead>
            <tbody>
              {runs.length === 0 && (
                <tr>
                  <td colSpan={8} className="muted">No run yet on this server.</td>
                </tr>
              )}
              {runs.map((r) => {
                const going = isGoing(r.status as RunStatus);
                return (
                  <tr key={r.run_id} data-testid="replay-run" data-run={r.run_id} data-status={r.status} className={`${record?.run_id === r.run_id ? "current" : ""}${going ? " going" : ""}`}>
                    <td>{r.program}</td>
                    <td><code>{r.run_id}</code></td>
                    <td>{r.status}{r.error_code ? ` (${r.error_code})` : ""}</td>
                    <td>{clock(r.started_at)}</td>
                    <td>{r.counts?.steps ?? ""}</td>
                    <td>
                      {going ? (
                        <button data-testid={`runs-show-${r.run_id}`} onClick={() => props.onShowRun(r)} title="Show this run in the editor: its program, the running node, trace, variables, timeline">Show</button>
                      ) : (
                        <button data-testid={`replay-open-${r.run_id}`} onClick={() => void c.openRun(r.run_id)}>Replay</button>
                      )}
                    </td>
                    <td>
                      {!going && <input type="radio" name="compare-a" data-testid={`compare-a-${r.run_id}`} checked={pair.a === r.run_id} onChange={() => setPair((p) => ({ ...p, a: r.run_id }))} />}
                    </td>
                    <td>
                      {!going && <input type="radio" name="compare-b" data-testid={`compare-b-${r.run_id}`} checked={pair.b === r.run_id} onChange={() => setPair((p) => ({ ...p, b: r.run_id }))} />}
                    </td>
                  </tr>
                );
              })}
            </tbody>
          </table>
        )}
        {pair.a && pair.b && <CompareRuns a={pair.a} b={pair.b} labelOf={props.labelOf} />}
      </div>
    </section>
  );
}
