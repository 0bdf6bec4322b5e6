// Opens a tactile recording the way Foxglove does and checks every message
// against its channel's schema; prints a JSON report, exits 1 on any problem.
//
//   node tools/viewer-check/check-recording.mjs FILE.mcap
//
// Readers: @mcap/core's indexed reader (the one Foxglove's app reads MCAP
// with; zstd and lz4 chunks through @mcap/support), then decode.mjs for
// each channel. Independent of the Rust writer on purpose: nothing here is
// shared with it.

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { decoderFor, plainSample } from "./decode.mjs";

const path = process.argv[2];
if (!path) {
  console.error("usage: check-recording.mjs FILE.mcap");
  process.exit(2);
}

const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buffer = new Uint8Array(Number(size));
    const { bytesRead } = await handle.read(buffer, 0, buffer.length, Number(offset));
    if (bytesRead !== buffer.length) throw new Error(`short read at ${offset}`);
    return buffer;
  },
};

const errors = [];
const fail = (message) => {
  if (errors.length < 20) errors.push(message);
};

const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: await loadDecompressHandlers(),
});

// One decoder per channel, built from its schema record alone.
const decoders = new Map();
const channels = [];
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  const entry = {
    topic: channel.topic,
    messageEncoding: channel.messageEncoding,
    schemaName: schema?.name ?? null,
    schemaEncoding: schema?.encoding ?? null,
    metadata: Object.fromEntries(channel.metadata),
    count: 0,
  };
  channels.push(entry);
  if (!schema) {
    fail(`${channel.topic}: no schema (Foxglove shows the topic but cannot name its fields)`);
    continue;
  }
  try {
    decoders.set(channel.id, decoderFor(channel.messageEncoding, schema.encoding, schema.data));
  } catch (e) {
    fail(`${channel.topic}: ${e.message}`);
  }
}

const byTopic = new Map(channels.map((c) => [c.topic, c]));
const samples = {};
const decoder = new TextDecoder();
let total = 0;
for await (const message of reader.readMessages()) {
  total += 1;
  const channel = reader.channelsById.get(message.channelId);
  const entry = byTopic.get(channel.topic);
  entry.count += 1;
  const d = decoders.get(message.channelId);
  if (!d) continue;
  try {
    const decoded = d(message.data, decoder);
    if (d.kind === "ros1") {
      const sample = plainSample(decoded);
      const s = (samples[channel.topic] ??= { count: 0, predicted: 0, first: sample, last: sample });
      s.count += 1;
      s.last = sample;
      if (decoded.flags & 2) s.predicted += 1;
    }
  } catch (e) {
    fail(`${channel.topic} #${entry.count}: ${e.message}`);
  }
}

const stats = reader.statistics;
if (!stats) {
  fail("no statistics record");
} else {
  if (stats.messageCount !== BigInt(total)) {
    fail(`statistics count ${stats.messageCount} messages, the chunks hold ${total}`);
  }
  for (const [id, count] of stats.channelMessageCounts) {
    const entry = byTopic.get(reader.channelsById.get(id)?.topic);
    if (!entry || BigInt(entry.count) !== count) {
      fail(`channel ${id}: statistics count ${count}, read ${entry?.count}`);
    }
  }
}
await handle.close();

const report = {
  profile: reader.header.profile,
  library: reader.header.library,
  messages: total,
  channels,
  samples,
  errors,
};
console.log(JSON.stringify(report));
process.exit(errors.length === 0 ? 0 : 1);
