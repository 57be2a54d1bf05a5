// What the web tests share: the Node bundle of the client (INBETWEEN_WEB_BUILD/node/
// inbetween.mjs, built by the inbetween_web target), a running `inbetween serve` on free
// loopback ports, and a bounded run of a command.
import { execFile, spawn } from "node:child_process";
import { connect, createServer } from "node:net";
import path from "node:path";
import { pathToFileURL } from "node:url";

export const WEB_BUILD = process.env.INBETWEEN_WEB_BUILD;
export const INBETWEEN = process.env.INBETWEEN_BIN;
export const SOURCE_DIR = process.env.INBETWEEN_SOURCE_DIR;

// Whether this build's `inbetween serve` has the HTTP/WebSocket listener (--http-listen): the
// tests that need one skip, saying so, against a server without it.
export async function serverHasWebSocket() {
  const help = await run(INBETWEEN, ["serve", "--help"]);
  return help.stdout.includes("--http-listen");
}

export async function loadClient() {
  return import(pathToFileURL(path.join(WEB_BUILD, "node", "inbetween.mjs")).href);
}

export function freePort() {
  return new Promise((resolve, reject) => {
    const server = createServer();
    server.once("error", reject);
    server.listen(0, "127.0.0.1", () => {
      const { port } = server.address();
      server.close(() => resolve(port));
    });
  });
}

// Runs a command to its end within timeoutMs; resolves {code, stdout, stderr}.
export function run(file, args, { timeoutMs = 30000, env = process.env } = {}) {
  return new Promise((resolve) => {
    execFile(file, args, { timeout: timeoutMs, env, maxBuffer: 64 << 20 },
             (error, stdout, stderr) => resolve({ code: error ? (error.code ?? 1) : 0, stdout,
                                                  stderr, error }));
  });
}

// `inbetween serve` on free loopback ports: TCP (address) and HTTP/WebSocket (http). Rejects
// when it has not said where it listens within 15 s. stop() ends it (SIGTERM, then SIGKILL).
export async function startServer(extraArgs = [], ports = {}) {
  const tcp = ports.tcp ?? await freePort(), http = ports.http ?? await freePort();
  const child = spawn(INBETWEEN, ["serve", "--listen", `127.0.0.1:${tcp}`, "--http-listen",
                                  `127.0.0.1:${http}`, "--log-level", "warn", ...extraArgs],
                      { stdio: ["ignore", "pipe", "pipe"] });
  let output = "";
  child.stdout.on("data", (d) => (output += d));
  child.stderr.on("data", (d) => (output += d));
  const exited = new Promise((resolve) => child.once("exit", resolve));
  await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`the server did not start: ${output}`)), 15000);
    // Ready when the HTTP port takes a connection (the TCP one opens first).
    const poll = () => {
      const socket = connect(http, "127.0.0.1");
      socket.once("connect", () => {
        socket.destroy();
        clearTimeout(timer);
        resolve();
      });
      socket.once("error", () => {
        socket.destroy();
        if (child.exitCode === null) setTimeout(poll, 50);
      });
    };
    poll();
    child.once("exit", (code) => {
      clearTimeout(timer);
      reject(new Error(`the server exited (${code}) before listening: ${output}`));
    });
  });
  return {
    ports: { tcp, http },
    address: `127.0.0.1:${tcp}`,
    http: `127.0.0.1:${http}`,
    url: `ws://127.0.0.1:${http}/ws`,
    output: () => output,
    running: () => child.exitCode === null && child.signalCode === null,
    async stop() {
      if (child.exitCode !== null || child.signalCode !== null) return;
      child.kill("SIGTERM");
      const timer = setTimeout(() => child.kill("SIGKILL"), 10000);
      await exited;
      clearTimeout(timer);
    },
  };
}
