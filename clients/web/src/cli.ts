// `node clients/web/cli.mjs list|watch …`: the JavaScript client on the command line, with the
// options and the output of `inbetween client list|watch` (tools/client_command.cpp), over the
// server's WebSocket (--url ws://HOST:PORT/ws, or --server HOST:PORT of its HTTP listener).
// tests/web compares the two.
import {
  Client, ClientError, ConnectionLost, EncodingName, ServerError, Frame, LoopName, SpaceName, Subscription,
  SubscribeOptions,
} from "./client";
import { floatText } from "./format";
import { FramePrinter } from "./frame-print";

const DEFAULT_SERVER = "127.0.0.1:7451";

const USAGE = `Usage: node cli.mjs COMMAND [OPTIONS]
  list  [--server HOST:PORT | --url ws://HOST:PORT/ws] [--timeout S]
        one clip per line: name, tab, duration in seconds, tab, joint count, tab, float count
  watch CLIP [--server HOST:PORT | --url URL] [--count N] [--json] [--loop clamp|loop|pingpong]
        [--rate R] [--timeout S] [--space local|model] [--joints A,B,…]
        [--encoding float32|compact] [--reconnect]
        prints frames as \`inbetween client watch\` does
--server is the HTTP listener of \`inbetween serve\` (--http-listen, default ${DEFAULT_SERVER});
the client talks to its /ws.`;

class UsageError extends Error {}

interface Options {
  command: string;
  clip: string;
  url: string;
  server: string;
  timeoutS: number;
  count: number;
  json: boolean;
  loop: LoopName;
  rate: number;
  space: SpaceName;
  joints: string[];
  encoding: EncodingName;
  reconnect: boolean;
}

function choice<T extends string>(name: string, value: string, allowed: readonly T[]): T {
  if (!(allowed as readonly string[]).includes(value)) {
    throw new UsageError(`--${name}: ${value} not in {${allowed.join(",")}}`);
  }
  return value as T;
}

function number(name: string, value: string, check: (v: number) => boolean, what: string): number {
  const v = Number(value);
  if (value.trim() === "" || !Number.isFinite(v) || !check(v)) {
    throw new UsageError(`--${name}: '${value}' is not ${what}`);
  }
  return v;
}

function parse(argv: string[]): Options | null {
  const o: Options = {
    command: "", clip: "", url: "", server: DEFAULT_SERVER, timeoutS: 5, count: 0, json: false,
    loop: "loop", rate: 1, space: "local", joints: [], encoding: "float32", reconnect: false,
  };
  const positional: string[] = [];
  const flags = new Set(["json", "reconnect"]);
  for (let i = 0; i < argv.length; ++i) {
    const arg = argv[i];
    if (arg === "--help" || arg === "-h") return null;
    if (!arg.startsWith("--")) {
      positional.push(arg);
      continue;
    }
    let [name, value] = arg.slice(2).split(/=(.*)/s, 2) as [string, string | undefined];
    if (flags.has(name)) {
      if (value !== undefined) throw new UsageError(`--${name} takes no value`);
      if (name === "json") o.json = true;
      else o.reconnect = true;
      continue;
    }
    if (value === undefined) {
      if (i + 1 >= argv.length) throw new UsageError(`--${name} needs a value`);
      value = argv[++i];
    }
    switch (name) {
      case "url": o.url = value; break;
      case "server": o.server = value; break;
      case "timeout": o.timeoutS = number(name, value, (v) => v > 0, "a positive number"); break;
      case "count":
        o.count = number(name, value, (v) => Number.isInteger(v) && v >= 0, "a count (0 or more)");
        break;
      case "loop": o.loop = choice(name, value, ["clamp", "loop", "pingpong"] as const); break;
      case "rate": o.rate = number(name, value, () => true, "a number"); break;
      case "space": o.space = choice(name, value, ["local", "model"] as const); break;
      case "joints": o.joints = value.split(","); break;
      case "encoding": o.encoding = choice(name, value, ["float32", "compact"] as const); break;
      default: throw new UsageError(`the option --${name} is not known`);
    }
  }
  o.command = positional.shift() ?? "";
  if (o.command === "list") {
    const watchOnly = ["count", "json", "loop", "rate", "space", "joints", "encoding", "reconnect"];
    for (const name of watchOnly) {
      if (argv.some((a) => a === `--${name}` || a.startsWith(`--${name}=`))) {
        throw new UsageError(`the option --${name} is not known to list`);
      }
    }
  } else if (o.command === "watch") {
    o.clip = positional.shift() ?? "";
    if (!o.clip) throw new UsageError("watch: the clip is required");
  } else {
    throw new UsageError(o.command ? `unknown command '${o.command}' (list or watch)`
                                   : "a command is required (list or watch)");
  }
  if (positional.length) throw new UsageError(`unexpected argument '${positional[0]}'`);
  if (o.encoding === "compact" && o.space !== "local") {
    throw new UsageError("--encoding compact needs --space local");
  }
  if (!o.url) {
    if (!/^(\[[^\]]+\]|[^:\s]+):\d+$/.test(o.server)) {
      throw new UsageError(`--server: '${o.server}' is not HOST:PORT (the port is required)`);
    }
    o.url = `ws://${o.server}/ws`;
  } else if (!/^wss?:\/\//.test(o.url)) {
    throw new UsageError(`--url: '${o.url}' is not a ws:// or wss:// URL`);
  }
  return o;
}

const write = (line: string) =>
  new Promise<void>((resolve) => process.stdout.write(line + "\n", () => resolve()));

async function connect(o: Options): Promise<Client> {
  return Client.connect(o.url, { clientName: "inbetween-web-cli", timeoutMs: o.timeoutS * 1000 });
}

async function list(o: Options): Promise<void> {
  const client = await connect(o);
  try {
    const clips = await client.listClips();
    if (!clips.length) {
      // Not on stdout, which stays one clip per line for scripts.
      process.stderr.write(`inbetween client: the server at ${o.url} serves no clips\n`);
      return;
    }
    for (const c of clips) {
      await write(`${c.name}\t${floatText(c.duration)}\t${c.jointCount}\t${c.floatCount}`);
    }
  } finally {
    client.close();
  }
}

function subscribeOptions(o: Options, startTime = 0): SubscribeOptions {
  return { clip: o.clip, loop: o.loop, rate: o.rate, space: o.space, joints: o.joints,
           encoding: o.encoding, startTime };
}

const sleep = (ms: number) => new Promise((resolve) => setTimeout(resolve, ms));

async function watch(o: Options): Promise<void> {
  const timeoutMs = o.timeoutS * 1000;
  const printer = new FramePrinter(o.json);
  let client = await connect(o);
  let lastClipTime = 0, reconnects = 0;
  try {
    let sub: Subscription = await client.subscribe(subscribeOptions(o));
    for (let n = 0; o.count === 0 || n < o.count; ++n) {
      let frame: Frame;
      try {
        frame = await client.nextFrame(timeoutMs);
      } catch (error) {
        // A fatal error (the server shutting down, say) ends the connection as a loss does.
        const lost = error instanceof ConnectionLost ||
                     (error instanceof ServerError && error.info.fatal);
        if (!o.reconnect || !lost) throw error;
        // Back off and try again until a frame's timeout has passed; the clip resumes at the
        // time its last frame showed, and the new subscription's sequence starts at 0.
        const deadline = performance.now() + timeoutMs;
        for (let backoffMs = 50; ; backoffMs = Math.min(1000, backoffMs * 2)) {
          try {
            client = await connect(o);
            sub = await client.subscribe(subscribeOptions(o, lastClipTime));
            break;
          } catch (retry) {
            if (performance.now() + backoffMs > deadline) throw retry;
            await sleep(backoffMs);
          }
        }
        process.stderr.write(`inbetween client: the connection was lost; reconnected to ` +
                             `${o.server} (${++reconnects})\n`);
        --n;
        continue;
      }
      lastClipTime = frame.clipTime;
      await write(printer.line(frame));
    }
    // Polite, not required: the server ends the subscription when the connection closes.
    await client.unsubscribe(sub.id).catch(() => undefined);
  } finally {
    client.close();
  }
}

export async function main(argv: string[]): Promise<number> {
  let options: Options | null;
  try {
    options = parse(argv);
  } catch (error) {
    process.stderr.write(`inbetween client: ${(error as Error).message}\n${USAGE}\n`);
    return 1;
  }
  if (!options) {
    process.stdout.write(USAGE + "\n");
    return 0;
  }
  try {
    await (options.command === "list" ? list(options) : watch(options));
    return 0;
  } catch (error) {
    const message = error instanceof ClientError || error instanceof Error
        ? error.message : String(error);
    process.stderr.write(`inbetween client: ${message}\n`);
    return 1;
  }
}
