// "Save as snippet": a name and a line of description for the selected nodes; the server's
// answer (a bad name, a node type a snippet cannot hold) is shown under the fields.
import { useRef, useState } from "react";

export function SaveSnippet(props: { count: number; onSave: (name: string, description: string) => Promise<void>; onClose: () => void }) {
  const [name, setName] = useState("");
  const [description, setDescription] = useState("");
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const nameField = useRef<HTMLInputElement>(null);
  const save = async () => {
    setBusy(true);
    try {
      await props.onSave(name.trim(), description.trim());
      props.onClose();
    } catch (e) {
      setError((e as Error).message);
      setBusy(false);
      setTimeout(() => nameField.current?.focus()); // the name is what to fix; Escape still closes
    }
  };
  return (
    <div
      className="save-snippet"
      data-testid="save-snippet"
      onKeyDown={(e) => {
        e.stopPropagation(); // the editor's shortcuts are not this box's keys
        if (e.key === "Escape") props.onClose();
      }}
    >
      <div className="title">Save the {props.count} selected node(s) as a snippet</div>
      <input
        autoFocus
        ref={nameField}
        data-testid="snippet-name"
        placeholder="name (letters, digits, _ or -)"
        value={name}
        onChange={(e) => setName(e.target.value)}
        onKeyDown={(e) => {
          if (e.key === "Enter" && name.trim()) void save();
        }}
      />
      <input data-testid="snippet-description" placeholder="what it does (optional)" value={description} onChange={(e) => setDescription(e.target.value)} />
      {error && <div className="error" data-testid="snippet-error">{error}</div>}
      <div className="buttons">
        <button data-testid="snippet-save" disabled={!name.trim() || busy} onClick={() => void save()}>
          Save
        </button>
        <button onClick={props.onClose}>Cancel</button>
      </div>
    </div>
  );
}
