// The 3D view (viser, served by the app at viser/): docked in the side panel, or enlarged.
import { useCallback, useEffect, useRef } from "react";

export function Viewer3D(props: {
  shown: boolean;
  big: boolean;
  connected: boolean;
  onShow: (v: boolean) => void;
  onBig: (v: boolean) => void;
  /** A press in the view: a new gesture (a gizmo drag) starts. */
  onPress: () => void;
}) {
  const frame = useRef<HTMLIFrameElement | null>(null);
  const onPress = useRef(props.onPress);
  onPress.current = props.onPress;
  const press = useCallback(() => onPress.current(), []);
  const attach = useCallback(() => {
    // The view is served by the app (same origin): its presses can be heard here.
    try {
      frame.current?.contentWindow?.addEventListener("pointerdown", press, true);
    } catch {
      // another origin: gizmo drags then coalesce until the next edit
    }
  }, [press]);
  useEffect(() => {
    const el = frame.current;
    return () => {
      try {
        el?.contentWindow?.removeEventListener("pointerdown", press, true);
      } catch {
        // gone with its frame
      }
    };
  }, [press, props.shown]);
  return (
    <section className={`viewer ${props.big && props.shown ? "big" : ""} ${props.shown ? "" : "hidden"}`}>
      <div className="viewer-head">
        3D view {props.connected ? "" : "(connecting…)"}
        <span>
          {props.shown && <button data-testid="enlarge-3d" onClick={() => props.onBig(!props.big)}>{props.big ? "dock" : "enlarge"}</button>}{" "}
          <button onClick={() => props.onShow(!props.shown)}>{props.shown ? "hide" : "show"}</button>
        </span>
      </div>
      {props.shown && (
        <div className="viewer-body">
          <iframe ref={frame} title="3D view" data-testid="viewer3d" src="viser/" onLoad={attach} />
        </div>
      )}
    </section>
  );
}
