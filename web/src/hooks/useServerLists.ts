// What the server offers the editor, fetched on open: the node catalog, cells, scenes, programs.
import { useCallback, useEffect, useState } from "react";
import { api, checkProtocol } from "../api";
import type { CellInfo, ProgramList, SceneInfo } from "../generated/api";
import type { Catalog } from "../types";

export interface ServerLists {
  catalog: Catalog | null;
  catalogError: string | null;
  cells: CellInfo[];
  scenes: SceneInfo[];
  scenesLoaded: boolean;
  /** The stored programs (null until listed). */
  programs: ProgramList | null;
  programsError: string | null;
  refreshPrograms: () => void;
}

export function useServerLists(onRefused: (why: string) => void): ServerLists {
  const [catalog, setCatalog] = useState<Catalog | null>(null);
  const [catalogError, setCatalogError] = useState<string | null>(null);
  const [cells, setCells] = useState<CellInfo[]>([]);
  const [scenes, setScenes] = useState<SceneInfo[]>([]);
  const [scenesLoaded, setScenesLoaded] = useState(false);
  const [programs, setPrograms] = useState<ProgramList | null>(null);
  const [programsError, setProgramsError] = useState<string | null>(null);
  const refreshPrograms = useCallback(() => void api.programs().then(setPrograms).catch(() => undefined), []);
  useEffect(() => {
    api
      .catalog()
      .then((c) => {
        const refused = checkProtocol(c.protocol);
        if (refused) onRefused(refused);
        else setCatalog(c);
      })
      .catch((e: Error) => setCatalogError(e.message));
    api.cells().then(setCells).catch(() => undefined);
    api
      .scenes()
      .then(setScenes)
      .catch(() => undefined)
      .finally(() => setScenesLoaded(true));
    api
      .programs()
      .then(setPrograms)
      .catch((e: Error) => setProgramsError(e.message));
  }, [onRefused]);
  return { catalog, catalogError, cells, scenes, scenesLoaded, programs, programsError, refreshPrograms };
}
