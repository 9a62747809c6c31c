// The official Foxglove WebSocket client (@foxglove/ws-protocol) against a
// live `telepass run --foxglove`: run by tests/foxglove_live.rs.
//
//   node check_live.mjs URL --topics T1,T2,.. --rows TOPIC --window-s S
//                       [--steps N --each K --timeout-s T] [--layout FILE] [--bad]
//
// Connects offering `foxglove.sdk.v1` (the SDK server's subprotocol; the
// client's own name for it is `foxglove.websocket.v1`), waits for every
// topic in --topics to be advertised with a JSON Schema, subscribes to every
// channel, validates every message against its channel's schema (ajv,
// draft 2020-12) for --window-s seconds (with --steps: until the --rows
// topic's rows span N steps and every --topics topic gave K messages, at
// most --timeout-s), and reports the --rows topic's steps as received with
// their t_s, `[step, t_s]`, for the caller to hold against the run's own
// rows: a client judges nothing by a rate. With --bad, four bad clients run meanwhile
// (one subscribes to everything and never reads, one sends garbage, one
// disconnects in the middle of a frame, one sends no WebSocket handshake).
// With --layout, every topic and field a layout's panels name must be
// advertised. Prints one JSON line; exit 0 when everything held.

import net from "node:net";
import { readFileSync } from "node:fs";
import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";
import ajv2020 from "ajv/dist/2020.js";

const { FoxgloveClient } = wsProtocol;
const SUBPROTOCOL = "foxglove.sdk.v1";

function args() {
  const a = process.argv.slice(2);
  const out = { url: a[0], topics: [], rows: null, windowS: 3, layout: null, bad: false, steps: 0, each: 1, timeoutS: 20 };
  for (let i = 1; i < a.length; i++) {
    if (a[i] === "--topics") out.topics = a[++i].split(",");
    else if (a[i] === "--rows") out.rows = a[++i];
    else if (a[i] === "--window-s") out.windowS = Number(a[++i]);
    else if (a[i] === "--layout") out.layout = a[++i];
    else if (a[i] === "--bad") out.bad = true;
    else if (a[i] === "--steps") out.steps = Number(a[++i]);
    else if (a[i] === "--each") out.each = Number(a[++i]);
    else if (a[i] === "--timeout-s") out.timeoutS = Number(a[++i]);
  }
  return out;
}

const opts = args();
const failures = [];
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// --- the good client ---------------------------------------------------------

const ws = new WebSocket(opts.url, [SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // id -> {channel, validate, topic}
const byTopic = new Map();
const stats = new Map(); // topic -> {n, invalid, first, last}
let subscribed = false;
let counting = false;
let negotiated = null;
const subs = new Map(); // subscription id -> channel id
const ajv = new (ajv2020.default ?? ajv2020)({ strict: false, allErrors: false });
const decoder = new TextDecoder();

let localAddr = null; // how the server's lines name this client
ws.on("open", () => {
  negotiated = ws.protocol;
  localAddr = `${ws._socket.localAddress}:${ws._socket.localPort}`;
});
client.on("error", (e) => failures.push(`client error: ${e?.message ?? e}`));
client.on("advertise", (list) => {
  for (const c of list) {
    let validate = null;
    if (c.encoding !== "json" || c.schemaEncoding !== "jsonschema") {
      failures.push(`${c.topic}: encoding ${c.encoding}/${c.schemaEncoding}, not json/jsonschema`);
    } else {
      try {
        validate = ajv.compile(JSON.parse(c.schema));
      } catch (e) {
        failures.push(`${c.topic}: schema does not compile: ${e.message}`);
      }
    }
    channels.set(c.id, { channel: c, validate });
    byTopic.set(c.topic, c);
    if (subscribed) subs.set(client.subscribe(c.id), c.id);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  if (!counting) return;
  const ch = channels.get(subs.get(subscriptionId));
  if (!ch) return;
  const topic = ch.channel.topic;
  const s = stats.get(topic) ?? { n: 0, invalid: 0, first: null, last: null, errors: [], steps: [] };
  stats.set(topic, s);
  s.n++;
  let msg;
  try {
    msg = JSON.parse(decoder.decode(data));
  } catch {
    s.invalid++;
    return;
  }
  if (ch.validate && !ch.validate(msg)) {
    s.invalid++;
    if (s.errors.length < 3) s.errors.push(ajv.errorsText(ch.validate.errors));
  }
  if (topic === opts.rows && typeof msg.step === "number") {
    if (s.first === null) s.first = msg.step;
    s.last = msg.step;
    s.steps.push([msg.step, msg.t_s]);
  }
});

async function until(cond, ms, what) {
  const t0 = Date.now();
  while (!cond()) {
    if (Date.now() - t0 > ms) {
      failures.push(`timed out waiting for ${what()}`);
      return false;
    }
    await sleep(20);
  }
  return true;
}

// --- bad clients -------------------------------------------------------------

// Subscribes to every channel it is told of, then never reads again.
function neverReads() {
  const bad = new WebSocket(opts.url, [SUBPROTOCOL]);
  let next = 1;
  bad.on("message", (data, isBinary) => {
    if (isBinary) return;
    const m = JSON.parse(data.toString());
    if (m.op === "advertise") {
      const subscriptions = m.channels.map((c) => ({ id: next++, channelId: c.id }));
      bad.send(JSON.stringify({ op: "subscribe", subscriptions }), () => bad._socket.pause());
    }
  });
  bad.on("error", () => {});
  return bad;
}

// Sends text that is not JSON, JSON the protocol does not know, and binary junk.
function garbage() {
  const bad = new WebSocket(opts.url, [SUBPROTOCOL]);
  bad.on("open", () => {
    for (let i = 0; i < 500; i++) {
      bad.send("this is not json");
      bad.send(JSON.stringify({ op: "no such op", n: i }));
      bad.send(JSON.stringify({ op: "subscribe", subscriptions: "nope" }));
      bad.send(Buffer.from([0xff, 0x00, 0x13, 0x37, i & 0xff]));
    }
  });
  bad.on("error", () => {});
  return bad;
}

// Completes the handshake by hand, then sends half a frame and hangs up.
function midMessage() {
  const u = new URL(opts.url);
  const s = net.connect(Number(u.port), u.hostname, () => {
    s.write(
      `GET / HTTP/1.1\r\nHost: ${u.host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n` +
        `Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n` +
        `Sec-WebSocket-Protocol: ${SUBPROTOCOL}\r\n\r\n`,
    );
  });
  let upgraded = false;
  s.on("data", (d) => {
    if (!upgraded && d.toString().startsWith("HTTP/1.1 101")) {
      upgraded = true;
      // A masked text frame announcing 1000 bytes, of which 10 come.
      const head = Buffer.from([0x81, 0x80 | 126, 0x03, 0xe8, 1, 2, 3, 4]);
      s.write(Buffer.concat([head, Buffer.alloc(10, 0x41)]), () => s.destroy());
    }
  });
  s.on("error", () => {});
  return s;
}

// No WebSocket at all: an HTTP request that is not an upgrade.
function noHandshake() {
  const u = new URL(opts.url);
  const s = net.connect(Number(u.port), u.hostname, () => {
    s.write("GARBAGE / HTTP/1.0\r\n\r\n", () => s.end());
  });
  s.on("error", () => {});
  s.on("data", () => {});
  return s;
}

// --- layout ------------------------------------------------------------------

// Every message path (`/topic.field...`) a layout's panels name.
function layoutPaths(layout) {
  const paths = [];
  const walk = (v) => {
    if (Array.isArray(v)) v.forEach(walk);
    else if (v && typeof v === "object") Object.values(v).forEach(walk);
    else if (typeof v === "string" && /^\/[a-z_]+\/[a-z_]+\/[a-z_]+\.[a-z_]/.test(v)) paths.push(v);
  };
  walk(layout.configById);
  // A user script's inputs are topics too (its output is derived).
  for (const node of Object.values(layout.userNodes ?? {})) {
    const m = /inputs = \[([^\]]*)\]/.exec(node.sourceCode);
    for (const t of m ? m[1].matchAll(/"([^"]+)"/g) : []) paths.push(`${t[1]}.t_s`);
  }
  return paths;
}

function checkLayout(file) {
  const layout = JSON.parse(readFileSync(file, "utf8"));
  const paths = layoutPaths(layout);
  if (paths.length === 0) failures.push(`${file}: names no message path`);
  const missing = [];
  for (const p of paths) {
    const dot = p.indexOf(".");
    const topic = p.slice(0, dot);
    const field = p.slice(dot + 1).split(/[.[{@]/)[0];
    const c = byTopic.get(topic);
    const props = c ? JSON.parse(c.schema).properties ?? {} : {};
    if (!c || !(field in props)) missing.push(p);
  }
  if (missing.length) failures.push(`layout paths not served: ${missing.join(", ")}`);
  return paths.length;
}

// --- the run -----------------------------------------------------------------

const want = () => opts.topics.filter((t) => !byTopic.has(t));
await until(() => negotiated !== null, 10000, () => "the WebSocket to open");
await until(() => want().length === 0, 30000, () => `advertised topics: ${want().join(", ")}`);
subscribed = true;
for (const [id] of channels) subs.set(client.subscribe(id), id);
const bad = opts.bad ? [neverReads(), garbage(), midMessage(), noHandshake()] : [];
await sleep(300); // the subscriptions reach the server
counting = true;
if (opts.steps > 0) {
  // Judged by what came, not by how fast: until the rows span N steps and
  // every topic gave K messages (a loaded machine only makes it longer).
  const enough = () => {
    const r = stats.get(opts.rows);
    const spanned = r && r.first !== null ? r.last - r.first + 1 : 0;
    return spanned >= opts.steps && opts.topics.every((t) => (stats.get(t)?.n ?? 0) >= opts.each);
  };
  const short = () => {
    const r = stats.get(opts.rows);
    const spanned = r && r.first !== null ? r.last - r.first + 1 : 0;
    const few = opts.topics.filter((t) => (stats.get(t)?.n ?? 0) < opts.each);
    return `${opts.steps} steps of ${opts.rows} (${spanned} so far) and ${opts.each} messages on: ${few.join(", ")}`;
  };
  await until(enough, opts.timeoutS * 1000, short);
} else {
  await sleep(opts.windowS * 1000);
}
counting = false;
const layoutChecked = opts.layout ? checkLayout(opts.layout) : 0;

if (negotiated !== SUBPROTOCOL) failures.push(`negotiated ${negotiated}, not ${SUBPROTOCOL}`);
const topics = {};
for (const [t, s] of stats) {
  topics[t] = { messages: s.n, invalid: s.invalid };
  if (s.invalid) failures.push(`${t}: ${s.invalid} of ${s.n} messages invalid: ${s.errors.join("; ")}`);
}
for (const t of opts.topics) if (!stats.get(t)?.n) failures.push(`${t}: no message`);
let rows = null;
if (opts.rows) {
  const s = stats.get(opts.rows);
  if (s && s.first !== null) {
    const span = s.last - s.first + 1;
    // Whether a missing step is a fault is the caller's to judge, against
    // the run's own rows and what the server and the writers said.
    rows = { received: s.n, steps_spanned: span, steps: s.steps };
  } else failures.push(`${opts.rows}: no row with a step`);
}
for (const b of bad) (b.terminate ?? b.destroy).call(b);
client.close();
console.log(
  JSON.stringify({ ok: failures.length === 0, negotiated, client: localAddr, rows, layout_paths: layoutChecked, failures, topics }),
);
process.exit(failures.length === 0 ? 0 : 1);
