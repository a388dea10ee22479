// Quick-add: type on the canvas (or double-click it, or drop a wire on it) and pick a node type
// by name; Enter adds the first match where the pointer is, wired from the port the wire came from.
import { useEffect, useMemo, useRef, useState } from "react";
import type { NodeTypeInfo } from "../types";
import { matchesSearch } from "./Palette";

export interface QuickAddAt {
  /** Where the popup opens and the node goes (screen coordinates). */
  x: number;
  y: number;
  /** What was typed to open it. */
  text: string;
  /** The port a dropped wire came from: the new node is wired from it. */
  from?: { node: string; port: string };
}

/** The node types matching `q`, those whose title starts with it first, then by title. */
export function quickMatches(types: NodeTypeInfo[], q: string, limit = 8): NodeTypeInfo[] {
  const s = q.trim().toLowerCase();
  const hits = types.filter((t) => matchesSearch(t, s));
  const rank = (t: NodeTypeInfo) => (t.title.toLowerCase().startsWith(s) ? 0 : t.title.toLowerCase().includes(s) ? 1 : 2);
  return hits.sort((a, b) => rank(a) - rank(b) || a.title.localeCompare(b.title)).slice(0, limit);
}

export function QuickAdd(props: { at: QuickAddAt; types: NodeTypeInfo[]; onPick: (type: string) => void; onClose: () => void }) {
  const [text, setText] = useState(props.at.text);
  const [index, setIndex] = useState(0);
  const input = useRef<HTMLInputElement>(null);
  const hits = useMemo(() => quickMatches(props.types, text), [props.types, text]);
  useEffect(() => input.current?.focus(), []);
  useEffect(() => setIndex(0), [text]);
  const pick = (t: NodeTypeInfo | undefined) => (t ? props.onPick(t.type) : undefined);
  return (
    <div
      className="quick-add"
      data-testid="quick-add"
      style={{ left: props.at.x, top: props.at.y }}
      onMouseDown={(e) => e.stopPropagation()}
      onKeyDown={(e) => e.stopPropagation()}
    >
      <input
        ref={input}
        data-testid="quick-add-input"
        placeholder={props.at.from ? `Add a node after “${props.at.from.port}”…` : "Add a node…"}
        value={text}
        onChange={(e) => setText(e.target.value)}
        onBlur={props.onClose}
        onKeyDown={(e) => {
          if (e.key === "Escape") props.onClose();
          else if (e.key === "Enter") pick(hits[index]);
          else if (e.key === "ArrowDown") setIndex((i) => Math.min(hits.length - 1, i + 1));
          else if (e.key === "ArrowUp") setIndex((i) => Math.max(0, i - 1));
          else return;
          e.preventDefault();
        }}
      />
      <ul>
        {hits.map((t, i) => (
          <li
            key={t.type}
            className={`fam-${t.family} ${i === index ? "current" : ""}`}
            data-testid={`quick-add-${t.type}`}
            title={t.doc}
            onMouseDown={(e) => {
              e.preventDefault(); // keep the input's focus until the pick is done
              pick(t);
            }}
            onMouseEnter={() => setIndex(i)}
          >
            {t.title} <span className="family">{t.family}</span>
          </li>
        ))}
        {hits.length === 0 && <li className="none">No node type matches “{text}”</li>}
      </ul>
    </div>
  );
}
