// Where the canvas looks: the whole routine at a readable zoom, a node brought into view.
import { useReactFlow } from "@xyflow/react";
import { useCallback, type RefObject } from "react";
import type { FlowNodeData } from "../FlowNode";
import { NODE_WIDTH } from "../layout";

/** Below this zoom card text is hard to read: the view scrolls instead of shrinking further. */
const MIN_FIT_ZOOM = 0.75;

export function useCanvasView(flowRef: RefObject<HTMLDivElement | null>) {
  const rf = useReactFlow();
  /**
   * Show the whole routine when it fits at a readable zoom; otherwise show its top (the entry) at
   * the smallest readable zoom, and the rest of the flow is reached by scrolling.
   */
  const showRoutine = useCallback(() => {
    const nodes = rf.getNodes();
    const el = flowRef.current;
    if (!nodes.length || !el) return;
    const b = rf.getNodesBounds(nodes);
    const w = el.clientWidth;
    const h = el.clientHeight;
    const pad = 40;
    const fit = Math.min(1, (w - 2 * pad) / Math.max(b.width, 1), (h - 2 * pad) / Math.max(b.height, 1));
    if (fit >= MIN_FIT_ZOOM) {
      void rf.fitView({ padding: 0.08, maxZoom: 1, duration: 0 });
      return;
    }
    const z = MIN_FIT_ZOOM;
    // Too wide: centre on the entry, where a reader starts.
    const entry = nodes.find((n) => (n.data as FlowNodeData).entry);
    const ex = entry ? entry.position.x + (entry.measured?.width ?? NODE_WIDTH) / 2 : b.x + b.width / 2;
    const x = b.width * z <= w - 2 * pad ? (w - b.width * z) / 2 - b.x * z : Math.min(pad - b.x * z, Math.max(w - pad - (b.x + b.width) * z, w / 2 - ex * z));
    const y = b.height * z <= h - 2 * pad ? (h - b.height * z) / 2 - b.y * z : pad + 16 - b.y * z;
    void rf.setViewport({ x, y, zoom: z });
  }, [rf, flowRef]);

  const showSoon = useCallback(() => {
    // Twice: once the cards are drawn, and again once they have been measured.
    setTimeout(showRoutine, 40);
    setTimeout(showRoutine, 160);
  }, [showRoutine]);

  /** Centre the view on a card at (x, y), zooming in to a readable size. */
  const centreOn = useCallback(
    (x: number, y: number) => void rf.setCenter(x + NODE_WIDTH / 2, y + 40, { zoom: Math.max(rf.getZoom(), 1), duration: 300 }),
    [rf],
  );

  /** Pan (at the same zoom) to the card at (x, y) when it is off screen. */
  const keepInSight = useCallback(
    (x: number, y: number) => {
      const box = flowRef.current?.getBoundingClientRect();
      if (!box) return;
      const a = rf.flowToScreenPosition({ x, y });
      const b = rf.flowToScreenPosition({ x: x + NODE_WIDTH, y: y + 80 });
      if (a.x < box.left || a.y < box.top + 40 || b.x > box.right || b.y > box.bottom) {
        void rf.setCenter(x + NODE_WIDTH / 2, y + 60, { zoom: rf.getZoom(), duration: 200 });
      }
    },
    [rf, flowRef],
  );

  return { rf, showRoutine, showSoon, centreOn, keepInSight };
}
