// What the run is doing, in one line over the canvas; a failure names the node (click: show it).
// A run of a program edited since it started says so: its marks are of an earlier version.
import type { RunState } from "../state/run";

export function RunBanner(props: {
  run: RunState;
  /** The name a node is shown by (its label, else its type's title). */
  labelOf: (routine: string, node: string) => string;
  onFocus: (routine: string | null | undefined, node: string | null | undefined) => void;
  /** The program has been edited since this run started. */
  earlierVersion?: boolean;
}) {
  const { run } = props;
  if (run.status === "idle") return null;
  const where = run.active ? `${run.active.routine} / ${run.active.node}` : "";
  const lost = run.link === "reconnecting" ? " · connection lost, reconnecting…" : "";
  let text: string;
  let target: { routine?: string | null; node?: string | null } | null = null;
  switch (run.status) {
    case "starting":
      text = "Starting the run…";
      break;
    case "running":
    case "paused": {
      const p = run.status === "paused" ? run.paused : null;
      // Paused before a node: which one (by the name its card shows) and why.
      const head = p
        ? `Paused before ${props.labelOf(p.routine, p.node)}${p.reason === "pause" ? "" : ` (${p.reason})`} · ${p.routine} / ${p.node}`
        : `${run.status === "running" ? "Running" : "Paused"}${where ? ` at ${where}` : ""}`;
      text = `${head} · ${run.t.toFixed(1)} s · ${run.trace.length} steps${lost}`;
      if (p) target = p;
      else if (run.active) target = run.active;
      break;
    }
    case "finished":
      text = `Finished in ${run.t.toFixed(1)} s · ${run.trace.length} steps`;
      break;
    case "stopped":
      text = `Stopped after ${run.t.toFixed(1)} s`;
      break;
    case "failed":
    case "aborted": {
      const e = run.error;
      const what = run.status === "failed" ? "Failed" : "Aborted";
      const inside = e?.inside ? ` (inside: ${props.labelOf(e.inside.routine, e.inside.node)} · ${e.inside.routine} / ${e.inside.node})` : "";
      text = `${what}${e?.node ? ` at ${e.routine} / ${e.node}${inside}` : ""}: ${e?.message ?? (run.result ? "no reason given" : "waiting for the server's reason…")}${e?.code ? ` (${e.code})` : ""}`;
      if (e?.inside) target = e.inside;
      else if (e?.node) target = e;
      break;
    }
  }
  const earlier = props.earlierVersion && run.status !== "starting";
  if (earlier) text += " · a run of an earlier version: the program has been edited since";
  return (
    <div
      className={`run-banner run-${run.status === "aborted" ? "failed" : run.status} ${target ? "clickable" : ""} ${earlier ? "earlier" : ""}`}
      data-earlier={earlier ? "1" : "0"}
      data-testid="run-banner"
      data-link={run.link ?? ""}
      title={target ? "Show this node" : undefined}
      onClick={() => target && props.onFocus(target.routine, target.node)}
    >
      <span className="run-dot" />
      {text}
    </div>
  );
}
