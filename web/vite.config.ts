import { defineConfig } from "vite";
import react from "@vitejs/plugin-react";

// base './' so the bundle works under any sub-path; the API is proxied in `npm run dev`.
export default defineConfig({
  base: "./",
  plugins: [react()],
  // The layout engine (ELK, ~1.5 MB) is a chunk of its own, loaded only when a routine is laid out.
  build: { outDir: "dist", emptyOutDir: true, chunkSizeWarningLimit: 1500 },
  server: {
    proxy: {
      "/api": { target: "http://127.0.0.1:8000", ws: true },
      "/viser": { target: "http://127.0.0.1:8000", ws: true },
    },
  },
});
