// The node palette: the catalog's node types by family, searchable; those the open routine does
// not allow (the catalog's `allowed_in`) are dimmed.
import { useMemo, useState } from "react";
import type { SnippetInfo } from "../generated/api";
import type { Catalog, EditorRoutine, NodeTypeInfo } from "../types";

/** Whether a node of type `t` may be placed in a routine of `kind`, as the catalog states it. */
export function allowedIn(t: NodeTypeInfo, kind: EditorRoutine["kind"]): boolean {
  // a motion node alone in an ordinary routine is planned on its own (docs/language.md §5)
  return t.allowed_in === "any" || t.allowed_in === (kind === "plan" ? "plan" : "routine")
    || (t.motion && t.allowed_in === "plan" && kind === "routine");
}

/** Whether node type `t` matches the search text `q` (lower case): type, title, doc or family. */
export const matchesSearch = (t: NodeTypeInfo, q: string) => !q || `${t.type} ${t.title} ${t.doc} ${t.family}`.toLowerCase().includes(q);

export function Palette(props: {
  catalog: Catalog | null;
  catalogError: string | null;
  routine: EditorRoutine | undefined;
  onAdd: (type: string) => void;
  /** The workspace's snippets: double-click or drag one onto the canvas to insert it. */
  snippets?: SnippetInfo[];
  onAddSnippet?: (name: string) => void;
  onDeleteSnippet?: (name: string) => void;
}) {
  const [search, setSearch] = useState("");
  const { catalog } = props;
  const groups = useMemo(() => {
    const q = search.trim().toLowerCase();
    const out = new Map<string, NodeTypeInfo[]>();
    for (const fam of catalog?.families ?? []) out.set(fam, []);
    for (const t of catalog?.node_types ?? []) {
      if (t.allowed_in === "entry") continue;
      if (!matchesSearch(t, q)) continue;
      if (!out.has(t.family)) out.set(t.family, []);
      out.get(t.family)!.push(t);
    }
    return [...out.entries()].filter(([, v]) => v.length > 0);
  }, [catalog, search]);
  const kind = props.routine?.kind ?? "routine";
  return (
    <aside className="palette" data-testid="palette">
      <input data-testid="palette-search" placeholder="Search nodes…" value={search} onChange={(e) => setSearch(e.target.value)} />
      {props.catalogError && <div className="error">Node catalog unavailable: {props.catalogError}</div>}
      {groups.map(([fam, types]) => (
        <div key={fam} className="family">
          <div className="family-name">{fam}</div>
          {types.map((t) => {
            const allowed = allowedIn(t, kind);
            return (
              <div
                key={t.type}
                className={`palette-item fam-${fam} ${allowed ? "" : "dim"}`}
                data-testid={`palette-${t.type}`}
                data-allowed={allowed ? "1" : "0"}
                draggable
                title={allowed ? t.doc : `${t.doc}\n\nNot allowed in ${kind === "plan" ? "a plan-routine" : "an ordinary routine"}.`}
                onDragStart={(e) => {
                  e.dataTransfer.setData("application/kilobot-node", t.type);
                  e.dataTransfer.setData("text/plain", t.type);
                  e.dataTransfer.effectAllowed = "copy";
                }}
                onDoubleClick={() => props.onAdd(t.type)}
              >
                {t.title}
              </div>
            );
          })}
        </div>
      ))}
      {(() => {
        const q = search.trim().toLowerCase();
        const shown = (props.snippets ?? []).filter((sn) => !q || `${sn.name} ${sn.description}`.toLowerCase().includes(q));
        if (!shown.length) return null;
        return (
          <div className="family" data-testid="palette-snippets">
            <div className="family-name">snippets</div>
            {shown.map((sn) => (
              <div
                key={sn.name}
                className="palette-item snippet"
                data-testid={`snippet-${sn.name}`}
                draggable
                title={`${sn.description || sn.name}\n${sn.nodes} node(s): ${sn.types.join(", ")}\nDouble-click or drag onto the canvas to insert.`}
                onDragStart={(e) => {
                  e.dataTransfer.setData("application/kilobot-snippet", sn.name);
                  e.dataTransfer.effectAllowed = "copy";
                }}
                onDoubleClick={() => props.onAddSnippet?.(sn.name)}
              >
                {sn.name}
                {props.onDeleteSnippet && (
                  <button
                    className="snippet-delete"
                    data-testid={`snippet-delete-${sn.name}`}
                    title={`Delete the snippet ${sn.name}`}
                    onClick={(e) => {
                      e.stopPropagation();
                      if (window.confirm(`Delete the snippet ${sn.name}?`)) props.onDeleteSnippet!(sn.name);
                    }}
                  >
                    ×
                  </button>
                )}
              </div>
            ))}
          </div>
        );
      })()}
    </aside>
  );
}
