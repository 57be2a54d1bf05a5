// What the Node bundle (node/inbetween.mjs) exports: the client, its decoders and formatters,
// and the command line's main(), for cli.mjs and the tests.
export * from "./client";
export * from "./compact";
export * from "./format";
export * from "./frame-print";
export { main } from "./cli";
