// Reads an MCAP file with @mcap/core, the reader the Foxglove app uses, and prints one JSON
// report on stdout. Run by tests/integration/test_mcap_independent.py with NODE_PATH pointing
// at a node_modules folder holding @mcap/core, @mcap/support, @mcap/nodejs, and the decoders
// Foxglove uses for ROS 2 messages: @foxglove/rosmsg (the .msg parser) and
// @foxglove/rosmsg2-serialization (CDR).
//
//   node mcap_read.cjs indexed FILE   summary, statistics and every message through the indexes
//   node mcap_read.cjs stream FILE    every record from the start, as far as the file goes
//
// Every message payload is decoded by its channel's encoding (json: JSON.parse; cdr: the
// channel's ros2msg schema through Foxglove's CDR reader); the report lists, per topic, the
// count, the log-time order, the dotted paths of the numeric leaves (what a plot can
// address) and the first message as decoded.
"use strict";

const fs = require("node:fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");
const { FileHandleReadable } = require("@mcap/nodejs");
const { parse: parseMsg } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

function plain(value) {
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

class Decoders {
  constructor() {
    this.byChannel = new Map();
  }

  decoder(channel, schema) {
    let d = this.byChannel.get(channel.id);
    if (d === undefined) {
      if (channel.messageEncoding === "cdr" && schema?.encoding === "ros2msg") {
        const reader = new MessageReader(
          parseMsg(Buffer.from(schema.data).toString("utf8"), { ros2: true }),
        );
        d = (data) => plain(reader.readMessage(data));
      } else if (channel.messageEncoding === "json") {
        d = (data) => JSON.parse(Buffer.from(data).toString("utf8"));
      } else {
        d = () => {
          throw new Error(`no decoder for ${channel.messageEncoding}`);
        };
      }
      this.byChannel.set(channel.id, d);
    }
    return d;
  }
}

function numericPaths(value, prefix, out) {
  if (typeof value === "number") {
    out.add(prefix);
  } else if (Array.isArray(value)) {
    value.forEach((item, i) => numericPaths(item, `${prefix}[${i}]`, out));
  } else if (value !== null && typeof value === "object") {
    for (const [key, item] of Object.entries(value)) {
      numericPaths(item, prefix === "" ? key : `${prefix}.${key}`, out);
    }
  }
}

class Topics {
  constructor() {
    this.byTopic = new Map();
    this.badJson = 0;
  }

  add(topic, logTime, data, decode) {
    let entry = this.byTopic.get(topic);
    if (entry === undefined) {
      entry = { count: 0, lastLogTime: -1n, outOfOrder: 0, numeric: new Set(), first: null };
      this.byTopic.set(topic, entry);
    }
    entry.count += 1;
    if (logTime < entry.lastLogTime) entry.outOfOrder += 1;
    entry.lastLogTime = logTime;
    try {
      const message = decode(data);
      if (entry.count === 1) entry.first = message;
      if (entry.count <= 50) numericPaths(message, "", entry.numeric);
    } catch {
      this.badJson += 1;
    }
  }

  report() {
    const topics = {};
    for (const [topic, e] of this.byTopic) {
      topics[topic] = {
        count: e.count,
        out_of_order: e.outOfOrder,
        numeric: [...e.numeric].sort(),
        first: e.first,
      };
    }
    return { topics, bad_json: this.badJson };
  }
}

function schemaReport(schema, channels) {
  return {
    name: schema.name,
    encoding: schema.encoding,
    topics: channels.filter((c) => c.schemaId === schema.id).map((c) => c.topic),
    valid: (() => {
      try {
        const text = Buffer.from(schema.data).toString("utf8");
        if (schema.encoding === "ros2msg") parseMsg(text, { ros2: true });
        else JSON.parse(text);
        return true;
      } catch {
        return false;
      }
    })(),
  };
}

async function indexed(path, decompressHandlers) {
  const handle = await fs.promises.open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    const channels = [...reader.channelsById.values()];
    const topics = new Topics();
    const decoders = new Decoders();
    let lastLogTime = -1n;
    let globalOutOfOrder = 0;
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(msg.channelId);
      const decode = decoders.decoder(channel, reader.schemasById.get(channel.schemaId));
      topics.add(channel.topic, msg.logTime, msg.data, decode);
      if (msg.logTime < lastLogTime) globalOutOfOrder += 1;
      lastLogTime = msg.logTime;
    }
    const metadata = [];
    for await (const m of reader.readMetadata()) metadata.push(m.name);
    const attachments = [];
    for await (const a of reader.readAttachments({ validateCrcs: true })) {
      attachments.push({ name: a.name, media_type: a.mediaType, bytes: a.data.byteLength });
    }
    const stats = reader.statistics;
    const statisticsByTopic = {};
    if (stats !== undefined) {
      for (const [id, n] of stats.channelMessageCounts) {
        statisticsByTopic[reader.channelsById.get(id).topic] = Number(n);
      }
    }
    return {
      mode: "indexed",
      profile: reader.header.profile,
      library: reader.header.library,
      chunks: reader.chunkIndexes.length,
      compression: [...new Set(reader.chunkIndexes.map((c) => c.compression))],
      channels: channels.map((c) => ({
        topic: c.topic,
        message_encoding: c.messageEncoding,
        schema: reader.schemasById.get(c.schemaId)?.name ?? null,
      })),
      schemas: [...reader.schemasById.values()].map((s) => schemaReport(s, channels)),
      statistics: stats === undefined ? null : {
        message_count: Number(stats.messageCount),
        channel_count: stats.channelCount,
        by_topic: statisticsByTopic,
      },
      metadata,
      attachments,
      log_time_out_of_order: globalOutOfOrder,
      ...topics.report(),
    };
  } finally {
    await handle.close();
  }
}

function stream(path, decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(fs.readFileSync(path));
  const channels = new Map();
  const schemas = new Map();
  const topics = new Topics();
  const decoders = new Decoders();
  const records = {};
  let error = null;
  for (;;) {
    let record;
    try {
      record = reader.nextRecord();
    } catch (e) {
      error = String(e && e.message ? e.message : e);
      break;
    }
    if (record === undefined) break;
    records[record.type] = (records[record.type] ?? 0) + 1;
    if (record.type === "Schema") schemas.set(record.id, record);
    if (record.type === "Channel") channels.set(record.id, record);
    if (record.type === "Message") {
      const channel = channels.get(record.channelId);
      const decode = decoders.decoder(channel, schemas.get(channel.schemaId));
      topics.add(channel.topic, record.logTime, record.data, decode);
    }
  }
  return {
    mode: "stream",
    done: reader.done(),
    bytes_remaining: reader.bytesRemaining(),
    error,
    records,
    ...topics.report(),
  };
}

async function main() {
  const [mode, path] = process.argv.slice(2);
  if (!["indexed", "stream"].includes(mode) || path === undefined) {
    process.stderr.write("usage: node mcap_read.cjs indexed|stream FILE\n");
    process.exit(2);
  }
  const decompressHandlers = await loadDecompressHandlers();
  let report;
  try {
    report = mode === "indexed" ? await indexed(path, decompressHandlers) : stream(path, decompressHandlers);
  } catch (e) {
    report = { mode, error: String(e && e.message ? e.message : e) };
  }
  process.stdout.write(JSON.stringify(report) + "\n");
}

main().catch((e) => {
  process.stderr.write(`mcap_read: ${e && e.stack ? e.stack : e}\n`);
  process.exit(1);
});
