// Connects to a gateway's live view as Foxglove does, subscribes to every
// channel it advertises and checks each message against its schema; prints
// a JSON report, exits 1 on any problem.
//
//   node tools/viewer-check/check-live.mjs ws://127.0.0.1:8765 SECONDS
//
// It stops when the server closes the connection, or after SECONDS at the
// most, and reports how long it listened (`seconds`). It prints
// `subscribed` on standard error once it has subscribed to the channels,
// so that a test can start the stream after it.
//
// The client is @foxglove/ws-protocol's FoxgloveClient (the protocol
// library of Foxglove's app) over `ws`; messages are decoded with
// Foxglove's ROS 1 decoder and a JSON Schema validator, as in
// check-recording.mjs.

import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";

const { FoxgloveClient } = wsProtocol;
import { decoderFor, plainSample } from "./decode.mjs";

const [url, seconds] = [process.argv[2], Number(process.argv[3] ?? 3)];
if (!url || !(seconds > 0)) {
  console.error("usage: check-live.mjs ws://HOST:PORT SECONDS");
  process.exit(2);
}

const errors = [];
const fail = (message) => {
  if (errors.length < 20) errors.push(message);
};

const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const channels = new Map();
const bySubscription = new Map();
let serverName = null;
let subscribed = false;
const textDecoder = new TextDecoder();

client.on("error", (e) => fail(`connection: ${e?.message ?? e}`));
client.on("serverInfo", (info) => {
  serverName = info.name;
});
client.on("advertise", (advertised) => {
  for (const channel of advertised) {
    const entry = {
      topic: channel.topic,
      messageEncoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding ?? null,
      count: 0,
      first: null,
      last: null,
      maxLiveClients: null,
    };
    channels.set(channel.id, entry);
    try {
      entry.decoder = decoderFor(channel.encoding, channel.schemaEncoding, channel.schema);
    } catch (e) {
      fail(`${channel.topic}: ${e.message}`);
      continue;
    }
    bySubscription.set(client.subscribe(channel.id), entry);
  }
  if (!subscribed) {
    subscribed = true;
    console.error("subscribed");
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const entry = bySubscription.get(subscriptionId);
  if (!entry) {
    fail(`a message on unknown subscription ${subscriptionId}`);
    return;
  }
  entry.count += 1;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  try {
    const decoded = entry.decoder(bytes, textDecoder);
    if (entry.decoder.kind === "ros1") {
      entry.first ??= plainSample(decoded);
      entry.last = plainSample(decoded);
    } else if (entry.topic === "/stats") {
      const clients = decoded?.gateway?.live_clients;
      entry.maxLiveClients = Math.max(entry.maxLiveClients ?? 0, clients ?? 0);
    }
    if (typeof timestamp !== "bigint" || timestamp <= 0n) fail(`${entry.topic}: timestamp ${timestamp}`);
  } catch (e) {
    fail(`${entry.topic} #${entry.count}: ${e.message}`);
  }
});

const started = performance.now();
await new Promise((resolve) => {
  client.on("close", resolve);
  setTimeout(resolve, seconds * 1000);
});
client.close();

const report = {
  server: serverName,
  seconds: (performance.now() - started) / 1000,
  channels: [...channels.values()].map(({ decoder, ...rest }) => rest),
  errors,
};
if (channels.size === 0) fail("no channel advertised");
console.log(JSON.stringify(report));
process.exit(errors.length === 0 ? 0 : 1);
