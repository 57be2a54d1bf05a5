// node build.mjs --generated DIR --out DIR — bundles the viewer and the Node client with esbuild
// (from this folder's node_modules, offline). The CMake target inbetween_web runs it after
// `flatc --ts` has written the protocol code into --generated:
//   OUT/dist/index.html, viewer.js, viewer.css   the page `inbetween serve` serves (--web-root)
//   OUT/node/inbetween.mjs                       the client for Node (cli.mjs, tests/web)
import * as esbuild from "esbuild";
import { copyFileSync, existsSync, mkdirSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { parseArgs } from "node:util";

const here = path.dirname(fileURLToPath(import.meta.url));
const { values } = parseArgs({ options: { generated: { type: "string" }, out: { type: "string" } } });
if (!values.generated || !values.out) {
  console.error("usage: node build.mjs --generated DIR --out DIR");
  process.exit(1);
}
const protocol = path.resolve(values.generated, "inbetween_generated.ts");
if (!existsSync(protocol)) {
  console.error(`build.mjs: ${protocol} is missing (flatc --ts writes it)`);
  process.exit(1);
}
const dist = path.resolve(values.out, "dist");
const node = path.resolve(values.out, "node");
mkdirSync(dist, { recursive: true });
mkdirSync(node, { recursive: true });

const common = {
  bundle: true,
  // The generated files import "flatbuffers" from the build folder: resolve it here.
  nodePaths: [path.join(here, "node_modules")],
  alias: { "inbetween-protocol": protocol },
  target: "es2022",
  sourcemap: "linked",
  logLevel: "warning",
  legalComments: "none",
};
await esbuild.build({
  ...common,
  entryPoints: [path.join(here, "src", "viewer.ts")],
  outfile: path.join(dist, "viewer.js"),
  platform: "browser",
  format: "esm",
  minify: true,
});
await esbuild.build({
  ...common,
  entryPoints: [path.join(here, "src", "node.ts")],
  outfile: path.join(node, "inbetween.mjs"),
  platform: "node",
  format: "esm",
});
for (const file of ["index.html", "viewer.css"]) {
  copyFileSync(path.join(here, "src", file), path.join(dist, file));
}
