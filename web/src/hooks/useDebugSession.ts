// The debugging state of the open program: breakpoints (kept in this browser, per program, and
// sent to a going run as they change), the faults the next run injects, and the exception paths
// the runs of this program in this session have proved.
import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import { api } from "../api";
import type { FaultSpec } from "../generated/api";
import { liveBreakpoints, loadBreakpoints, noCoverage, storeBreakpoints, withRun, type Coverage } from "../state/debug";
import { isGoing, type RunState } from "../state/run";
import type { ProgramDoc } from "../types";

export interface DebugSession {
  /** Breakpoints (`routine/node`) of the open program. */
  breakpoints: ReadonlySet<string>;
  /** Those naming a node the program has, as a run is given them. */
  runBreakpoints: string[];
  toggleBreakpoint: (key: string) => void;
  clearBreakpoints: () => void;
  /** Faults every Run injects until they are removed. */
  faults: FaultSpec[];
  setFaults: (f: FaultSpec[]) => void;
  coverage: Coverage;
  resetCoverage: () => void;
}

const NO_FAULTS: FaultSpec[] = [];
const NO_COVERAGE = noCoverage();

export function useDebugSession(program: string, doc: ProgramDoc, run: RunState, onError: (text: string) => void): DebugSession {
  const [marks, setMarks] = useState<{ program: string; set: Set<string> }>(() => ({ program, set: loadBreakpoints(program) }));
  // Another program opened: its own breakpoints.
  const breakpoints = marks.program === program ? marks.set : loadBreakpoints(program);
  if (marks.program !== program) setMarks({ program, set: breakpoints });
  const [faultsOf, setFaultsOf] = useState<Record<string, FaultSpec[]>>({});
  const setFaults = useCallback((f: FaultSpec[]) => setFaultsOf((m) => ({ ...m, [program]: f })), [program]);
  const [coverage, setCoverage] = useState<Record<string, Coverage>>({});

  const toggleBreakpoint = useCallback(
    (key: string) =>
      setMarks((m) => {
        const set = new Set(m.set);
        if (set.has(key)) set.delete(key);
        else set.add(key);
        storeBreakpoints(m.program, set);
        return { program: m.program, set };
      }),
    [],
  );
  const clearBreakpoints = useCallback(
    () =>
      setMarks((m) => {
        storeBreakpoints(m.program, new Set());
        return { program: m.program, set: new Set() };
      }),
    [],
  );
  const runBreakpoints = useMemo(() => liveBreakpoints(doc, breakpoints), [doc, breakpoints]);

  // A going run is told of every change (it was given those of the moment it started).
  const sent = useRef<{ id: string | null; list: string }>({ id: null, list: "" });
  const going = isGoing(run.status) && !!run.id;
  const onErrorRef = useRef(onError);
  onErrorRef.current = onError;
  useEffect(() => {
    const list = JSON.stringify(runBreakpoints);
    if (!going || !run.id) return;
    if (sent.current.id !== run.id) {
      sent.current = { id: run.id, list };
      return;
    }
    if (sent.current.list === list) return;
    sent.current.list = list;
    api.setBreakpoints(run.id, runBreakpoints).catch((e: Error) => onErrorRef.current(`breakpoints not changed: ${e.message}`));
  }, [going, run.id, runBreakpoints]);

  // Each ended run of a program adds what it took to that program's coverage.
  const { id, result, program: ranProgram } = run;
  useEffect(() => {
    if (!id || !result || !ranProgram) return;
    setCoverage((c) => {
      const next = withRun(c[ranProgram] ?? noCoverage(), id, result);
      return next === c[ranProgram] ? c : { ...c, [ranProgram]: next };
    });
  }, [id, result, ranProgram]);
  const resetCoverage = useCallback(() => setCoverage((c) => ({ ...c, [program]: noCoverage() })), [program]);

  return {
    breakpoints,
    runBreakpoints,
    toggleBreakpoint,
    clearBreakpoints,
    faults: faultsOf[program] ?? NO_FAULTS,
    setFaults,
    coverage: coverage[program] ?? NO_COVERAGE,
    resetCoverage,
  };
}
