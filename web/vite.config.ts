import { defineConfig } from "vite";
import react from "@vitejs/plugin-react";

// base './' so the bundle works under any sub-path; the API is proxied in `npm run dev`.
export default defineConfig({
  base: "./",
  plugins: [react()],
  build: { outDir: "dist", emptyOutDir: true, chunkSizeWarningLimit: 1000 },
  server: {
    proxy: {
      "/api": { target: "http://127.0.0.1:8000", ws: true },
      "/viser": { target: "http://127.0.0.1:8000", ws: true },
    },
  },
});
