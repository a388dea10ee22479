// Debugging the open program: its breakpoints, the faults the next run injects (with how often
// the last run fired them), and the exception paths its runs have proved so far.
import { useState } from "react";
import type { FaultSpec } from "../generated/api";
import type { DebugSession } from "../hooks/useDebugSession";
import { faultWhere, NODE_KINDS, pathKey, proved, SERVICE_KINDS, type FaultKind } from "../state/debug";
import type { RunState } from "../state/run";
import type { NodeTypeInfo, ProgramDoc } from "../types";

type Focus = (routine: string | null | undefined, node: string | null | undefined) => void;

export function DebugPanel(props: {
  program: ProgramDoc;
  typeInfo: Map<string, NodeTypeInfo>;
  /** Service ids of the program's cell. */
  services: string[];
  debug: DebugSession;
  run: RunState;
  onFocus: Focus;
}) {
  const { program, typeInfo, debug, run, onFocus } = props;
  const [open, setOpen] = useState(false);
  const cov = proved(debug.coverage);
  const total = debug.coverage.ports.length;
  const labelOf = (key: string) => {
    const [r, id] = [key.slice(0, key.indexOf("/")), key.slice(key.indexOf("/") + 1)];
    const n = program.routines.find((x) => x.name === r)?.nodes.find((x) => x.id === id);
    return n ? n.label || typeInfo.get(n.type)?.title || n.type : "";
  };
  const fired = run.result?.faults ?? [];
  return (
    <section className={`debug ${open ? "open" : ""}`} data-testid="debug-panel">
      <button type="button" className="debug-head" data-testid="debug-toggle" aria-expanded={open} onClick={() => setOpen(!open)}>
        <b>Debug</b>
        <span>{debug.breakpoints.size} breakpoint{debug.breakpoints.size === 1 ? "" : "s"}</span>
        <span>{debug.faults.length} fault{debug.faults.length === 1 ? "" : "s"}</span>
        <span data-testid="coverage-count" data-proved={cov.proved.length} data-total={total} title="Exception ports taken by at least one run of this program in this session">
          {total ? `exception paths proved: ${cov.proved.length} of ${total}` : "exception paths: run to see"}
        </span>
      </button>
      {open && (
        <div className="debug-body">
          <h4>Breakpoints</h4>
          {debug.breakpoints.size === 0 ? (
            <p className="help">None. Click the dot in a card&apos;s top-left corner (or press F9 on the selected node): the run pauses before that node.</p>
          ) : (
            <ul className="debug-list" data-testid="breakpoint-list">
              {[...debug.breakpoints].sort().map((k) => (
                <li key={k} data-testid="breakpoint-item" data-key={k}>
                  <a onClick={() => onFocus(k.split("/")[0], k.split("/")[1])}>{k}</a> <span className="muted">{labelOf(k) || "(no such node)"}</span>
                  <button type="button" className="link" onClick={() => debug.toggleBreakpoint(k)}>remove</button>
                </li>
              ))}
              <li>
                <button type="button" className="link" data-testid="breakpoints-clear" onClick={debug.clearBreakpoints}>remove all</button>
              </li>
            </ul>
          )}

          <h4>Faults to inject</h4>
          <FaultForm program={program} services={props.services} onAdd={(f) => debug.setFaults([...debug.faults, f])} />
          {debug.faults.length === 0 ? (
            <p className="help">None: runs meet only the simulated cell&apos;s own failures.</p>
          ) : (
            <ul className="debug-list" data-testid="fault-list">
              {debug.faults.map((f, i) => (
                <li key={i} data-testid="fault-item">
                  <code>{f.kind}</code> at {faultWhere(f)}, {f.times}×{f.node && !labelOf(f.node) ? <span className="error"> (no such node: the run is refused)</span> : null}
                  <button type="button" className="link" onClick={() => debug.setFaults(debug.faults.filter((_, j) => j !== i))}>remove</button>
                </li>
              ))}
            </ul>
          )}
          {fired.length > 0 && (
            <ul className="debug-list" data-testid="fault-fired-list">
              {fired.map((f, i) => (
                <li key={i} data-testid="fault-fired" data-fired={f.fired}>
                  last run: <code>{f.kind}</code> at {faultWhere(f)} fired {f.fired} of {f.times}
                </li>
              ))}
            </ul>
          )}

          <h4>Exception paths</h4>
          {total === 0 ? (
            <p className="help">{debug.coverage.runs.length ? "The program has no exception ports." : "Run the program: its exception ports are listed with whether a run took them."}</p>
          ) : (
            <>
              <p className="help">
                {cov.proved.length} of {total} proved by {debug.coverage.runs.length} run{debug.coverage.runs.length === 1 ? "" : "s"} of this session; inject faults to take the others.{" "}
                <button type="button" className="link" data-testid="coverage-reset" onClick={debug.resetCoverage}>forget</button>
              </p>
              <ul className="debug-list coverage">
                {[...cov.unproved, ...cov.proved].map((p) => {
                  const times = debug.coverage.taken[pathKey(p)] ?? 0;
                  return (
                    <li key={pathKey(p)} className={times ? "taken" : "untaken"} data-testid="coverage-path" data-path={pathKey(p)} data-taken={times}>
                      <a onClick={() => onFocus(p.routine, p.node)}>{p.routine}/{p.node}</a> <code>{p.port}</code>{" "}
                      <span className="muted">{times ? `taken ${times}×` : "not taken yet"}</span>
                    </li>
                  );
                })}
              </ul>
            </>
          )}
        </div>
      )}
    </section>
  );
}

/** Where (a node of the program, or a service of the cell), what and how many times. */
function FaultForm(props: { program: ProgramDoc; services: string[]; onAdd: (f: FaultSpec) => void }) {
  const [where, setWhere] = useState("");
  const [kind, setKind] = useState<FaultKind>("plan_failure");
  const [times, setTimes] = useState(1);
  const service = where.startsWith("service:") ? where.slice("service:".length) : null;
  const kinds = service ? SERVICE_KINDS : NODE_KINDS;
  const k = kinds.includes(kind) ? kind : kinds[0];
  return (
    <div className="row wrap fault-form">
      <select data-testid="fault-where" value={where} onChange={(e) => setWhere(e.target.value)} title="Where the fault happens">
        <option value="">— node or service —</option>
        {props.program.routines.map((r) => (
          <optgroup key={r.name} label={`routine ${r.name}`}>
            {r.nodes
              .filter((n) => n.type !== "RoutineEntry" && n.type !== "PlanRoutineEntry" && n.type !== "RoutineExit")
              .map((n) => (
                <option key={n.id} value={`node:${r.name}/${n.id}`}>
                  {r.name}/{n.id}
                  {n.label ? ` · ${n.label}` : ""}
                </option>
              ))}
          </optgroup>
        ))}
        <optgroup label="services of the cell">
          {props.services.map((s) => (
            <option key={s} value={`service:${s}`}>
              {s}
            </option>
          ))}
        </optgroup>
      </select>
      <select data-testid="fault-kind" value={k} onChange={(e) => setKind(e.target.value as FaultKind)} title="What goes wrong">
        {kinds.map((x) => (
          <option key={x} value={x}>
            {x}
          </option>
        ))}
      </select>
      <input type="number" className="short" data-testid="fault-times" min={1} step={1} value={times} title="How many times it fires" onChange={(e) => setTimes(Math.max(1, Math.round(Number(e.target.value)) || 1))} />
      <button
        type="button"
        data-testid="fault-add"
        disabled={!where}
        onClick={() => {
          props.onAdd(service ? { node: null, service, kind: k, times } : { node: where.slice("node:".length), service: null, kind: k, times });
          setWhere("");
        }}
      >
        Add
      </button>
    </div>
  );
}
