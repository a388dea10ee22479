// The bottom panel: problems (diagnostics and the run's failure), trace, log, variables, timeline.
import type { Diagnostic } from "../generated/api";
import { SafeStatePanel } from "../SafeStatePanel";
import type { RunState } from "../state/run";
import { Timeline } from "../Timeline";
import { CycleStatsTable } from "./CycleStatsTable";
import type { CompileState } from "../hooks/useCompile";

export type BottomTab = "problems" | "log" | "variables" | "timeline" | "trace";

export function BottomPanel(props: {
  tab: BottomTab;
  onTab: (t: BottomTab) => void;
  diagnostics: Diagnostic[];
  compileState: CompileState;
  run: RunState;
  /** A replay's moment and the whole run's length: the timeline shows a cursor there. */
  replayAt?: { t: number; duration: number } | null;
  onFocus: (routine: string | null | undefined, node: string | null | undefined) => void;
}) {
  const { run, diagnostics, tab, onFocus } = props;
  const errors = diagnostics.filter((d) => d.severity === "error").length;
  const warnings = diagnostics.length - errors;
  return (
    <footer className="bottom">
      <div className="tabs">
        {(["problems", "trace", "log", "variables", "timeline"] as const).map((t) => (
          <div key={t} className={`tab ${tab === t ? "active" : ""}`} data-testid={`bottom-${t}`} onClick={() => props.onTab(t)}>
            {t === "problems" ? `Problems (${errors} errors, ${warnings} warnings)` : t}
          </div>
        ))}
        <span className={`compile compile-${props.compileState}`} data-testid="compile-state">
          {props.compileState === "unavailable" ? "compiler unavailable" : props.compileState}
        </span>
      </div>
      <div className="bottom-body">
        {tab === "problems" && (
          <ul className="problems" data-testid="problems">
            {run.error && (
              <li className="problem error run-error" data-testid="run-error" onClick={() => onFocus(run.error?.inside?.routine ?? run.error?.routine, run.error?.inside?.node ?? run.error?.node)}>
                <b>run failed</b> {run.error.code ? `${run.error.code}: ` : ""}
                {run.error.routine ? `${run.error.routine}/${run.error.node}${run.error.inside ? ` (failed inside, at ${run.error.inside.routine}/${run.error.inside.node})` : ""}: ` : ""}
                {run.error.message}
              </li>
            )}
            {diagnostics.length === 0 && !run.error && <li className="muted">No problems.</li>}
            {diagnostics.map((d, i) => (
              <li key={i} className={`problem ${d.severity}`} data-testid="problem" data-code={d.code} data-node={d.node ?? ""} onClick={() => onFocus(d.routine, d.node)}>
                <span className="code">{d.code}</span> {d.routine ? <span className="where">{d.routine}{d.node ? `/${d.node}` : ""}{d.port ? `:${d.port}` : ""}</span> : null} {d.message}
              </li>
            ))}
          </ul>
        )}
        {tab === "trace" && (
          <div>
            <div className="muted">
              {run.id ? `run ${run.id}: ${run.status}, t = ${run.t.toFixed(2)} s, ${run.trace.length} steps` : "No run yet: press Run."}
            </div>
            <ol className="trace" data-testid="trace">
              {run.trace.slice(-300).map((k, i) => (
                <li key={i} data-testid="trace-item" onClick={() => onFocus(k.split("/")[0], k.split("/")[1])}>{k}</li>
              ))}
            </ol>
            <SafeStatePanel result={run.result} />
            {run.result && <pre className="result" data-testid="run-result">{JSON.stringify(run.result, null, 2)}</pre>}
          </div>
        )}
        {tab === "log" && (
          <ul className="log" data-testid="log">
            {run.log.map((l, i) => (
              <li key={i} className={`log-${l.level}`}>
                <span className="muted">{l.t.toFixed(2)}s</span> [{l.level}] {l.node ? <a onClick={() => onFocus(l.routine, l.node)}>{l.routine}/{l.node}</a> : null} {l.text}
              </li>
            ))}
          </ul>
        )}
        {tab === "variables" && (
          <table className="vars" data-testid="variables">
            <tbody>
              {Object.entries(run.variables).sort().map(([k, v]) => (
                <tr key={k} data-testid={`var-${k}`}>
                  <td>{k}</td>
                  <td><code>{JSON.stringify(v).slice(0, 300)}</code></td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
        {tab === "timeline" && (
          <>
            <CycleStatsTable rows={run.plans} />
            <Timeline rows={run.plans} now={run.t} cursor={props.replayAt?.t} span={props.replayAt?.duration} />
          </>
        )}
      </div>
    </footer>
  );
}
