// Notes and groups on a routine's canvas (the routine's editor-only `notes` and `groups`,
// docs/language.md §1): a note is a resizable text card; a group is a labelled frame drawn
// around its nodes, which moves them when dragged. Neither changes what the program does.
import { NodeResizer, type Node, type NodeProps } from "@xyflow/react";
import { memo, useState } from "react";
import type { Group, Note } from "../generated/api";
import type { EditorRoutine } from "../types";

export const NOTE_PREFIX = "note:";
export const GROUP_PREFIX = "group:";
export const isDecor = (id: string) => id.startsWith(NOTE_PREFIX) || id.startsWith(GROUP_PREFIX);

/** Space between a group's frame and its nodes, and the height of its title bar (px). */
const PAD = 18;
const HEAD = 26;
export const NOTE_SIZE: [number, number] = [200, 96];

export interface NoteData extends Record<string, unknown> {
  text: string;
  onText: (text: string) => void;
  onResize: (x: number, y: number, w: number, h: number) => void;
}
export interface GroupData extends Record<string, unknown> {
  label: string;
  count: number;
  onLabel: (label: string) => void;
}
export type NoteNode = Node<NoteData, "note">;
export type GroupNode = Node<GroupData, "group">;

/** A text that turns into a field on double-click and is kept on Enter (Ctrl+Enter in a text area) or blur. */
function EditableText(props: { value: string; multiline?: boolean; placeholder: string; testid: string; onChange: (v: string) => void }) {
  const [editing, setEditing] = useState<string | null>(null);
  if (editing === null)
    return (
      <div className={`decor-text ${props.value ? "" : "muted"}`} data-testid={props.testid} onDoubleClick={() => setEditing(props.value)}>
        {props.value || props.placeholder}
      </div>
    );
  const done = () => {
    props.onChange(editing.trim() ? editing : "");
    setEditing(null);
  };
  const common = {
    autoFocus: true,
    className: "nodrag nowheel",
    "data-testid": `${props.testid}-edit`,
    value: editing,
    onBlur: done,
    onKeyDown: (e: React.KeyboardEvent) => {
      e.stopPropagation(); // Delete and the editor's letters are the text's here
      if (e.key === "Escape") setEditing(null);
      else if (e.key === "Enter" && (!props.multiline || e.ctrlKey || e.metaKey)) done();
    },
  };
  return props.multiline ? (
    <textarea {...common} onChange={(e) => setEditing(e.target.value)} />
  ) : (
    <input {...common} onChange={(e) => setEditing(e.target.value)} />
  );
}

export const NoteView = memo(function NoteView({ data, selected }: NodeProps<NoteNode>) {
  return (
    <div className={`canvas-note ${selected ? "selected" : ""}`}>
      <NodeResizer isVisible={selected} minWidth={120} minHeight={50} onResizeEnd={(_e, p) => data.onResize(p.x, p.y, p.width, p.height)} />
      <EditableText value={data.text} multiline placeholder="Double-click to write a note" testid="note-text" onChange={data.onText} />
    </div>
  );
});

export const GroupView = memo(function GroupView({ data, selected }: NodeProps<GroupNode>) {
  return (
    <div className={`canvas-group ${selected ? "selected" : ""}`} title={`${data.count} node(s); drag the title to move them together`}>
      <div className="canvas-group-head">
        <EditableText value={data.label} placeholder="Group" testid="group-label" onChange={data.onLabel} />
      </div>
    </div>
  );
});

/** The frame of a group: around the boxes of its nodes that exist (null when none does). */
export function groupBox(g: Group, boxOf: (id: string) => { x: number; y: number; w: number; h: number } | null) {
  const boxes = (g.nodes ?? []).map(boxOf).filter((b) => b !== null);
  if (!boxes.length) return null;
  const x = Math.min(...boxes.map((b) => b.x)) - PAD;
  const y = Math.min(...boxes.map((b) => b.y)) - PAD - HEAD;
  const right = Math.max(...boxes.map((b) => b.x + b.w)) + PAD;
  const bottom = Math.max(...boxes.map((b) => b.y + b.h)) + PAD;
  return { x, y, w: right - x, h: bottom - y };
}

/** A fresh id among `taken`: `prefix1`, `prefix2`, … */
export const freshDecorId = (prefix: string, taken: { id: string }[]) => {
  for (let i = 1; ; i++) if (!taken.some((t) => t.id === `${prefix}${i}`)) return `${prefix}${i}`;
};

/** `r` with a new note at (x, y); returns its id. */
export function addNote(r: EditorRoutine, x: number, y: number): string {
  const notes: Note[] = r.notes ?? [];
  const id = freshDecorId("note", notes);
  r.notes = [...notes, { id, text: "", position: [Math.round(x), Math.round(y)], size: NOTE_SIZE }];
  return id;
}

/** `r` with a new group framing `nodes`; returns its id. */
export function addGroup(r: EditorRoutine, nodes: string[], label = "Group"): string {
  const groups: Group[] = r.groups ?? [];
  const id = freshDecorId("group", groups);
  r.groups = [...groups, { id, label, nodes }];
  return id;
}

/** `r` without the notes and groups `ids` (RF ids, with their prefix); their nodes stay. */
export function removeDecor(r: EditorRoutine, ids: string[]) {
  if (r.notes) r.notes = r.notes.filter((n) => !ids.includes(NOTE_PREFIX + n.id));
  if (r.groups) r.groups = r.groups.filter((g) => !ids.includes(GROUP_PREFIX + g.id));
}
