// node clients/web/screenshot.mjs --out FILE.png [--library DIR] [--clips A,B,…]
// A picture of the viewer for the docs (docs/viewer.png): starts `inbetween serve` (the demo
// library, plus --library's files) on free loopback ports, opens the page in headless Chromium
// with the clips as characters (default: every clip served, at most six), waits for them to
// stream and saves the page. INBETWEEN_BIN names the executable (default: build/release's).
import { spawn } from "node:child_process";
import { createServer } from "node:net";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { parseArgs } from "node:util";

import { chromium } from "playwright-core";

const here = path.dirname(fileURLToPath(import.meta.url));
const { values } = parseArgs({ options: { out: { type: "string" }, library: { type: "string" },
                                          clips: { type: "string" } } });
if (!values.out) {
  console.error("usage: node screenshot.mjs --out FILE.png [--library DIR] [--clips A,B,…]");
  process.exit(1);
}
const inbetween = process.env.INBETWEEN_BIN ?? path.join(here, "../../build/release/tools/inbetween");
const freePort = () => new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => {
    const { port } = s.address();
    s.close(() => resolve(port));
  });
});
const [tcp, http] = [await freePort(), await freePort()];
const args = ["serve", "--listen", `127.0.0.1:${tcp}`, "--http-listen", `127.0.0.1:${http}`,
              "--log-level", "warn"];
if (values.library) args.push("--library", values.library);
const server = spawn(inbetween, args, { stdio: ["ignore", "pipe", "inherit"] });
const deadline = setTimeout(() => {
  console.error("screenshot.mjs: no picture within 60 s");
  server.kill();
  process.exit(1);
}, 60000);
await new Promise((resolve) => server.stdout.on("data", (d) => d.includes("viewer:") && resolve()));
const browser = await chromium.launch({
  executablePath: process.env.INBETWEEN_CHROMIUM ?? "/usr/bin/chromium",
  args: [...(process.getuid?.() === 0 ? ["--no-sandbox"] : []), "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"],
});
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 720 } });
  await page.goto(`http://127.0.0.1:${http}/`);
  await page.evaluate(() => window.inbetweenViewer.ready);
  const clips = values.clips?.split(",") ??
      (await page.evaluate(() => window.inbetweenViewer.clips())).slice(0, 6);
  for (const clip of clips) await page.evaluate((c) => window.inbetweenViewer.addCharacter(c), clip);
  // A second of streaming, so the readouts have their figures.
  await page.waitForTimeout(1500);
  await page.screenshot({ path: values.out });
  console.log(`${values.out}: ${clips.join(", ")}`);
} finally {
  await browser.close();
  server.kill("SIGTERM");
  clearTimeout(deadline);
}
