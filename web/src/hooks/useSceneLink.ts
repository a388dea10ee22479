// The link to the 3D view: the selected target parameter is shown there (its gizmo), and the
// gizmo's moves come back as edits of that parameter.
import { useEffect, useRef, useState } from "react";
import { api, checkProtocol, wsUrl } from "../api";
import type { ParamEditedMessage, SelectRequest, ServerMessage } from "../generated/api";

/** Wait before opening the scene's stream again after it closed (ms). */
const RETRY_MS = 2000;

export function useSceneLink(opts: {
  /** Whether the 3D view is shown (nothing is selected in it otherwise). */
  shown: boolean;
  /** What the 3D view shows for the selection. */
  selection: SelectRequest;
  onParamEdited: (msg: ParamEditedMessage) => void;
  onRefused: (why: string) => void;
}): { connected: boolean } {
  const [connected, setConnected] = useState(false);
  const optsRef = useRef(opts);
  optsRef.current = opts;
  // The selection last sent (a gizmo edit echoes its own value: it is not sent back).
  const lastSent = useRef("");

  const { shown, selection } = opts;
  const key = JSON.stringify(selection);
  useEffect(() => {
    if (!shown || key === lastSent.current) return;
    lastSent.current = key;
    api.select(JSON.parse(key) as SelectRequest).catch(() => undefined);
  }, [shown, key]);

  useEffect(() => {
    let ws: WebSocket | null = null;
    let stop = false;
    let retry: ReturnType<typeof setTimeout> | undefined;
    const connect = () => {
      const sock = new WebSocket(wsUrl("api/scene/events"));
      ws = sock;
      sock.onopen = () => setConnected(true);
      sock.onclose = () => {
        setConnected(false);
        if (!stop) retry = setTimeout(connect, RETRY_MS);
      };
      sock.onmessage = (m) => {
        const msg = JSON.parse(m.data as string) as ServerMessage;
        if (msg.type === "hello") {
          const refused = checkProtocol(msg.protocol);
          if (refused) {
            optsRef.current.onRefused(refused);
            stop = true;
            sock.close();
          }
        } else if (msg.type === "param_edited") {
          const sel = optsRef.current.selection;
          lastSent.current = JSON.stringify({ ...sel, value: msg.value ?? null });
          optsRef.current.onParamEdited(msg);
        }
      };
    };
    connect();
    return () => {
      stop = true;
      clearTimeout(retry);
      ws?.close();
    };
  }, []);
  return { connected };
}
