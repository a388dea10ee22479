// Debugging a program: its breakpoints, the faults the next run injects, and which exception
// paths the runs of this session have proved (docs/language.md §8 *Faults*, *Breakpoints*).
import type { ExceptionPort, FaultSpec, RunResult } from "../generated/api";
import type { ProgramDoc } from "../types";

/** `routine/node`: how a breakpoint or a fault names a node (unambiguous in any program). */
export const nodeKey = (routine: string, node: string) => `${routine}/${node}`;
/** `routine/node/port`: one exception path. */
export const pathKey = (p: Pick<ExceptionPort, "routine" | "node" | "port">) => `${p.routine}/${p.node}/${p.port}`;

/** The breakpoints that name a node of the program (a deleted node's is left out). */
export function liveBreakpoints(doc: ProgramDoc, breakpoints: ReadonlySet<string>): string[] {
  const have = new Set(doc.routines.flatMap((r) => r.nodes.map((n) => nodeKey(r.name, n.id))));
  return [...breakpoints].filter((b) => have.has(b)).sort();
}

/** Breakpoints are the editor's, not the program file's: kept in this browser, per program. */
const storageKey = (program: string) => `kilobot.breakpoints.${program}`;

export function loadBreakpoints(program: string): Set<string> {
  if (!program) return new Set();
  try {
    const v: unknown = JSON.parse(window.localStorage.getItem(storageKey(program)) ?? "[]");
    return new Set(Array.isArray(v) ? v.filter((x): x is string => typeof x === "string") : []);
  } catch {
    return new Set();
  }
}

export function storeBreakpoints(program: string, breakpoints: ReadonlySet<string>): void {
  if (!program) return;
  try {
    if (breakpoints.size) window.localStorage.setItem(storageKey(program), JSON.stringify([...breakpoints].sort()));
    else window.localStorage.removeItem(storageKey(program));
  } catch {
    // Storage full or refused: the breakpoints still hold for this page.
  }
}

export type FaultKind = FaultSpec["kind"];
export const NODE_KINDS: FaultKind[] = ["plan_failure", "error", "timeout", "drop"];
/** A fault at a service makes its calls fail: `error` or `timeout` only. */
export const SERVICE_KINDS: FaultKind[] = ["error", "timeout"];

/** Where a fault is, as people read it. */
export const faultWhere = (f: Pick<FaultSpec, "node" | "service">) => (f.node ? f.node : `service ${f.service}`);

/** The exception paths the runs of one program in this session have shown. */
export interface Coverage {
  /** Runs counted (each once). */
  runs: string[];
  /** The program's exception ports, as the latest run found them. */
  ports: ExceptionPort[];
  /** Times each path (`pathKey`) was taken, summed over the runs. */
  taken: Record<string, number>;
}

export const noCoverage = (): Coverage => ({ runs: [], ports: [], taken: {} });

/** The coverage after one more ended run (a run counted already changes nothing). */
export function withRun(c: Coverage, runId: string, result: RunResult): Coverage {
  if (c.runs.includes(runId)) return c;
  const paths = result.exception_paths;
  if (!paths) return c;
  const taken = { ...c.taken };
  for (const p of paths.taken) taken[pathKey(p)] = (taken[pathKey(p)] ?? 0) + (p.times ?? 1);
  const ports = [...paths.taken, ...paths.untaken].map((p) => ({ routine: p.routine, node: p.node, port: p.port, times: null }));
  ports.sort((a, b) => pathKey(a).localeCompare(pathKey(b)));
  return { runs: [...c.runs, runId], ports, taken };
}

/** The program's exception paths split into proved (taken by some run) and not yet. */
export function proved(c: Coverage): { proved: ExceptionPort[]; unproved: ExceptionPort[] } {
  const yes = c.ports.filter((p) => c.taken[pathKey(p)]);
  const no = c.ports.filter((p) => !c.taken[pathKey(p)]);
  return { proved: yes, unproved: no };
}
