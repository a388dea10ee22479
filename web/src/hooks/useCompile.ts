// Compile as you edit: the program is compiled a moment after it last changed.
import { useEffect, useState } from "react";
import { api, ApiError } from "../api";
import type { Diagnostic } from "../generated/api";
import type { ProgramDoc } from "../types";

export type CompileState = "idle" | "compiling" | "ok" | "errors" | "unavailable";

/** Quiet time after an edit before the program is compiled (ms). */
const DEBOUNCE_MS = 300;

export function useCompile(program: ProgramDoc): { diagnostics: Diagnostic[]; state: CompileState } {
  const [diagnostics, setDiagnostics] = useState<Diagnostic[]>([]);
  const [state, setState] = useState<CompileState>("idle");
  useEffect(() => {
    let cancelled = false;
    setState("compiling");
    const h = setTimeout(() => {
      api
        .compile(program)
        .then((r) => {
          if (cancelled) return;
          setDiagnostics(r.diagnostics);
          setState(r.ok ? "ok" : "errors");
        })
        .catch((e: ApiError) => {
          if (cancelled) return;
          // 0: not sent (the page refuses a server speaking another protocol).
          const unavailable = e.status === 503 || e.status === 0;
          setState(unavailable ? "unavailable" : "errors");
          if (!unavailable) setDiagnostics([{ severity: "error", code: "E_FORMAT", routine: null, node: null, port: null, message: e.message }]);
        });
    }, DEBOUNCE_MS);
    return () => {
      cancelled = true;
      clearTimeout(h);
    };
  }, [program]);
  return { diagnostics, state };
}
