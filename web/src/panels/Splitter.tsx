// A drag bar that resizes a panel; `onMove` gets the pointer offset since the press.
export function Splitter(props: { dir: "col" | "row"; onStart: () => void; onMove: (d: number) => void; testid: string }) {
  return (
    <div
      className={`splitter splitter-${props.dir}`}
      data-testid={props.testid}
      onPointerDown={(e) => {
        e.preventDefault();
        const el = e.currentTarget;
        el.setPointerCapture(e.pointerId);
        const x0 = e.clientX;
        const y0 = e.clientY;
        props.onStart();
        const move = (m: PointerEvent) => props.onMove(props.dir === "col" ? m.clientX - x0 : m.clientY - y0);
        const up = () => {
          el.removeEventListener("pointermove", move);
          el.removeEventListener("pointerup", up);
        };
        el.addEventListener("pointermove", move);
        el.addEventListener("pointerup", up);
      }}
    />
  );
}
