// Sizes of the resizable panels, kept in the browser between visits.
import { useEffect, useRef, useState } from "react";

const LAYOUT_KEY = "kilobot.ide.layout";

export interface PanelSizes { side: number; bottom: number; viewer: number }
const DEFAULT_SIZES: PanelSizes = { side: 440, bottom: 190, viewer: 0.58 };

function loadSizes(): PanelSizes {
  try {
    const s = JSON.parse(localStorage.getItem(LAYOUT_KEY) ?? "{}") as Partial<PanelSizes>;
    return { ...DEFAULT_SIZES, ...s };
  } catch {
    return DEFAULT_SIZES;
  }
}

/** The sizes, and a resize that starts at a press (`start`) and follows the pointer (`move`). */
export function usePanelSizes() {
  const [sizes, setSizes] = useState<PanelSizes>(loadSizes);
  const atPress = useRef(sizes);
  useEffect(() => {
    localStorage.setItem(LAYOUT_KEY, JSON.stringify(sizes));
  }, [sizes]);
  const start = () => {
    atPress.current = sizes;
  };
  /** Resize from the sizes at the press: `fn` gets them and returns the new ones. */
  const move = (fn: (at: PanelSizes) => Partial<PanelSizes>) => setSizes((z) => ({ ...z, ...fn(atPress.current) }));
  return { sizes, start, move };
}
