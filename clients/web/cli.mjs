// node clients/web/cli.mjs list|watch … [--url ws://HOST:PORT/ws | --server HOST:PORT]
// The JavaScript client's command line, with `inbetween client list|watch`'s options and
// output. It runs the bundle the inbetween_web target builds: $INBETWEEN_WEB_BUILD/node/
// inbetween.mjs (INBETWEEN_WEB_BUILD = BUILD_DIR/clients/web), by default scripts/run's
// build/release. Node 20 has WebSocket only behind --experimental-websocket: without it this
// file runs itself again with the flag.
import { spawnSync } from "node:child_process";
import { existsSync } from "node:fs";
import path from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const args = process.argv.slice(2);

if (typeof WebSocket === "undefined") {
  if (process.env.INBETWEEN_WEB_REEXEC) {
    console.error("inbetween client: this Node has no WebSocket, even with " +
                  "--experimental-websocket (Node 20.10 or newer is needed)");
    process.exit(1);
  }
  const run = spawnSync(process.execPath,
                        ["--experimental-websocket", "--disable-warning=ExperimentalWarning",
                         fileURLToPath(import.meta.url), ...args],
                        { stdio: "inherit", env: { ...process.env, INBETWEEN_WEB_REEXEC: "1" } });
  process.exit(run.status ?? 1);
}

const build = process.env.INBETWEEN_WEB_BUILD ?? path.join(here, "..", "..", "build", "release",
                                                           "clients", "web");
const bundle = path.join(build, "node", "inbetween.mjs");
if (!existsSync(bundle)) {
  console.error(`inbetween client: ${bundle} is missing: build the inbetween_web target ` +
                "(scripts/run does), or set INBETWEEN_WEB_BUILD to BUILD_DIR/clients/web");
  process.exit(1);
}
const { main } = await import(pathToFileURL(bundle).href);
process.exitCode = await main(args);
