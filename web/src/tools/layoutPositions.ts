// Auto-layout positions of program files, computed by the editor's own layout (Node, no DOM):
//   node layout-positions.mjs CATALOG.json PROGRAM.json... > positions.json
// (bundled into node_modules/.cache/layout-positions/) prints {file: {routine: {node: [x, y]}}}; tests/e2e/layout_samples.py writes them into the files.
// @ts-expect-error -- Node's fs at run time; the editor's build has no Node type definitions.
import { readFileSync } from "node:fs";
import { layoutRoutine } from "../layout";
import type { Catalog, ProgramDoc } from "../types";

declare const process: { argv: string[] };

const [catalogPath, ...files] = process.argv.slice(2);
const catalog = JSON.parse(readFileSync(catalogPath, "utf8")) as Catalog;
const types = new Map(catalog.node_types.map((t) => [t.type, t]));
const out: Record<string, Record<string, Record<string, [number, number]>>> = {};
for (const f of files) {
  const doc = JSON.parse(readFileSync(f, "utf8")) as ProgramDoc;
  out[f] = {};
  for (const r of doc.routines) out[f][r.name] = Object.fromEntries(await layoutRoutine(doc, r, types));
}
console.log(JSON.stringify(out));
