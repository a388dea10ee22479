// The workspace's snippets (GET /api/snippets), refreshed after a save or a delete.
import { useCallback, useEffect, useState } from "react";
import { api } from "../api";
import type { SnippetBody, SnippetInfo } from "../generated/api";

export function useSnippets(onError: (text: string) => void) {
  const [snippets, setSnippets] = useState<SnippetInfo[]>([]);
  const refresh = useCallback(() => {
    api.snippets().then((l) => setSnippets(l.snippets), (e: Error) => onError(`snippets: ${e.message}`));
  }, [onError]);
  useEffect(refresh, [refresh]);
  const save = useCallback(
    async (name: string, body: SnippetBody) => {
      await api.saveSnippet(name, body);
      refresh();
    },
    [refresh],
  );
  const remove = useCallback(
    async (name: string) => {
      await api.deleteSnippet(name);
      refresh();
    },
    [refresh],
  );
  return { snippets, save, remove };
}
