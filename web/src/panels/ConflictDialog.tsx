// A save refused because the program was saved elsewhere since it was opened (409): what differs
// between the editor's program ("mine") and the stored one ("theirs"), and the choice: keep mine
// (saved over theirs, which stays in the history), take theirs (mine is dropped), or go on editing.
import { diffPrograms } from "../programDiff";
import type { ProgramDoc } from "../types";
import { ProgramDiff } from "./ProgramDiff";

export interface Conflict {
  name: string;
  /** The revision the editor's program was opened at. */
  base: number;
  /** The stored revision now (0: the program was deleted elsewhere). */
  current: number;
  /** The stored program now (null: deleted, or not readable). */
  theirs: ProgramDoc | null;
  /** The editor's program the save was refused for. */
  mine: ProgramDoc;
}

export function ConflictDialog(props: { conflict: Conflict; onKeepMine: () => void; onTakeTheirs: () => void; onCancel: () => void }) {
  const { conflict: c } = props;
  const items = c.theirs ? diffPrograms(c.mine, c.theirs) : [];
  return (
    <div className="conflict" data-testid="conflict-dialog" role="dialog" aria-label="Saved elsewhere">
      <div className="conflict-head">
        <b>{c.name} was saved elsewhere</b>
        <span className="muted">
          {c.current
            ? `you edited revision ${c.base}; the stored one is now revision ${c.current}`
            : `it was deleted elsewhere since you opened revision ${c.base}`}
        </span>
      </div>
      {c.theirs && (
        <div className="conflict-body">
          <div className="muted">What differs between your program and theirs (revision {c.current}):</div>
          <ProgramDiff items={items} aLabel="mine" bLabel={`theirs (rev ${c.current})`} testid="conflict-diff" />
        </div>
      )}
      <div className="conflict-actions">
        <button data-testid="conflict-overwrite" className="primary" onClick={props.onKeepMine} title={c.current ? `Save my program as revision ${c.current + 1}; theirs stays in the history` : "Save my program again"}>
          Keep mine
        </button>
        {c.theirs && (
          <button data-testid="conflict-reload" onClick={props.onTakeTheirs} title="Open their program; my changes are dropped">
            Take theirs
          </button>
        )}
        <button data-testid="conflict-cancel" onClick={props.onCancel} title="Go on editing without saving">
          Cancel
        </button>
      </div>
    </div>
  );
}
