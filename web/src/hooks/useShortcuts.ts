// The editor's keyboard shortcuts. In a form field only Ctrl+S is the editor's (it saves the
// program, never the page); every other key there is the field's own.
import { useEffect, useRef } from "react";

export interface Shortcuts {
  save: () => void;
  undo: () => void;
  redo: () => void;
  copy: () => void;
  paste: () => void;
  selectAll: () => void;
  fit: () => void;
  layout: () => void;
  /** F9: set or remove the breakpoint of the selected node. */
  breakpoint: () => void;
}

const inField = (t: EventTarget | null) => {
  const el = t as HTMLElement | null;
  return !!el && (el.tagName === "INPUT" || el.tagName === "TEXTAREA" || el.tagName === "SELECT" || el.isContentEditable);
};

export function useShortcuts(handlers: Shortcuts): void {
  const ref = useRef(handlers);
  ref.current = handlers;
  useEffect(() => {
    const onKey = (e: KeyboardEvent) => {
      const h = ref.current;
      const mod = e.ctrlKey || e.metaKey;
      const key = e.key.toLowerCase();
      if (mod && key === "s") {
        e.preventDefault();
        // The field's pending text is the program's already: its change was applied as typed.
        h.save();
        return;
      }
      if (inField(e.target)) return;
      if (mod && key === "z" && !e.shiftKey) { e.preventDefault(); h.undo(); }
      else if (mod && (key === "y" || (key === "z" && e.shiftKey))) { e.preventDefault(); h.redo(); }
      else if (mod && key === "c") h.copy();
      else if (mod && key === "v") h.paste();
      else if (mod && key === "a") { e.preventDefault(); h.selectAll(); }
      else if (!mod && e.key === "f") h.fit();
      else if (!mod && e.key === "l") h.layout();
      else if (!mod && e.key === "F9") { e.preventDefault(); h.breakpoint(); }
    };
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, []);
}
