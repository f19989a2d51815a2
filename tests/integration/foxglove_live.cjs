// A Foxglove WebSocket client (@foxglove/ws-protocol over the npm ws package) that subscribes
// to every channel a server advertises, decodes each message against its channel's advertised
// schema, and prints one JSON report on stdout. Run by tests/integration/test_foxglove_live.py
// with NODE_PATH pointing at a node_modules folder holding @foxglove/ws-protocol, ws,
// @foxglove/rosmsg and @foxglove/rosmsg2-serialization (how Foxglove decodes ROS 2 CDR).
//
//   node foxglove_live.cjs ws://HOST:PORT SECONDS
//
// JSON channels (schema encoding jsonschema) are parsed and checked against their JSON Schema
// (type, properties, required, additionalProperties, items, sizes, const, enum, oneOf, min,
// max); CDR channels (ros2msg) are read with Foxglove's CDR reader and every field of the
// schema must come out, a number where the schema says a number. The report has, per topic,
// the count, the wall times of the first and last message [ms since the client started],
// the first and last log times [ns], the errors (at most five), the first 20 messages and the
// last one.
"use strict";

const WebSocket = require("ws");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse: parseMsg } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

const [url, secondsText] = process.argv.slice(2);
const seconds = Number(secondsText || "5");
const started = Date.now();

function plain(value) {
  if (typeof value === "bigint") return Number(value);
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

const TYPES = {
  object: (v) => v !== null && typeof v === "object" && !Array.isArray(v),
  array: Array.isArray,
  string: (v) => typeof v === "string",
  boolean: (v) => typeof v === "boolean",
  integer: Number.isInteger,
  number: (v) => typeof v === "number" && Number.isFinite(v),
  null: (v) => v === null,
};

function validate(schema, value, path, errors) {
  if (schema.type !== undefined) {
    const types = Array.isArray(schema.type) ? schema.type : [schema.type];
    if (!types.some((t) => TYPES[t] && TYPES[t](value))) {
      errors.push(`${path}: expected ${types.join("/")}, got ${JSON.stringify(value)}`);
      return;
    }
  }
  if (schema.const !== undefined && value !== schema.const) errors.push(`${path}: not ${schema.const}`);
  if (schema.enum !== undefined && !schema.enum.includes(value)) errors.push(`${path}: not in enum`);
  if (schema.minimum !== undefined && value < schema.minimum) errors.push(`${path}: < minimum`);
  if (schema.maximum !== undefined && value > schema.maximum) errors.push(`${path}: > maximum`);
  if (schema.oneOf !== undefined) {
    const matches = schema.oneOf.filter((s) => {
      const e = [];
      validate(s, value, path, e);
      return e.length === 0;
    }).length;
    if (matches !== 1) errors.push(`${path}: matches ${matches} of oneOf`);
  }
  if (TYPES.object(value)) {
    const props = schema.properties || {};
    for (const name of schema.required || []) {
      if (!(name in value)) errors.push(`${path}: missing ${name}`);
    }
    for (const [name, item] of Object.entries(value)) {
      if (name in props) validate(props[name], item, `${path}.${name}`, errors);
      else if (schema.additionalProperties === false) errors.push(`${path}: unexpected ${name}`);
    }
  }
  if (Array.isArray(value)) {
    if (schema.minItems !== undefined && value.length < schema.minItems) errors.push(`${path}: too short`);
    if (schema.maxItems !== undefined && value.length > schema.maxItems) errors.push(`${path}: too long`);
    if (schema.items) value.forEach((v, i) => validate(schema.items, v, `${path}[${i}]`, errors));
  }
}

function cdrDecoder(schemaText) {
  const definitions = parseMsg(schemaText, { ros2: true });
  const reader = new MessageReader(definitions);
  const fields = definitions[0].definitions;
  return (data) => {
    const message = plain(reader.readMessage(data));
    const errors = [];
    for (const f of fields) {
      if (!(f.name in message)) {
        errors.push(`missing ${f.name}`);
        continue;
      }
      const values = f.isArray ? message[f.name] : [message[f.name]];
      if (f.isArray && f.arrayLength !== undefined && values.length !== f.arrayLength) {
        errors.push(`${f.name}: ${values.length} values, the schema says ${f.arrayLength}`);
      }
      const numeric = /^(float|int|uint)/.test(f.type);
      for (const v of values) {
        if (numeric && !(typeof v === "number" && Number.isFinite(v))) errors.push(`${f.name}: ${v}`);
        if (f.type === "bool" && typeof v !== "boolean") errors.push(`${f.name}: not a bool`);
      }
    }
    return { message, errors };
  };
}

const report = { url, channels: [], topics: {}, problems: [] };
const decoders = new Map();
const topicOf = new Map();

const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });

client.on("error", (e) => report.problems.push(`client: ${e && e.message ? e.message : e}`));
client.on("serverInfo", (info) => {
  report.server = { name: info.name, capabilities: info.capabilities };
});
client.on("advertise", (channels) => {
  for (const c of channels) {
    report.channels.push({
      topic: c.topic,
      encoding: c.encoding,
      schemaName: c.schemaName,
      schemaEncoding: c.schemaEncoding,
      schema: c.schema,
    });
    let decode;
    try {
      if (c.encoding === "json" && c.schemaEncoding === "jsonschema") {
        const schema = JSON.parse(c.schema);
        decode = (data) => {
          const message = JSON.parse(Buffer.from(data.buffer, data.byteOffset, data.byteLength).toString("utf8"));
          const errors = [];
          validate(schema, message, "$", errors);
          return { message, errors };
        };
      } else if (c.encoding === "cdr" && c.schemaEncoding === "ros2msg") {
        const read = cdrDecoder(c.schema);
        decode = (data) => read(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
      } else {
        report.problems.push(`${c.topic}: no decoder for ${c.encoding}/${c.schemaEncoding}`);
        continue;
      }
    } catch (e) {
      report.problems.push(`${c.topic}: schema: ${e.message}`);
      continue;
    }
    const id = client.subscribe(c.id);
    decoders.set(id, decode);
    topicOf.set(id, c.topic);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const topic = topicOf.get(subscriptionId);
  const t = report.topics[topic] || (report.topics[topic] = { count: 0, errors: [], first: [] });
  const now = Date.now() - started;
  let decoded;
  try {
    decoded = decoders.get(subscriptionId)(data);
  } catch (e) {
    decoded = { message: null, errors: [`decode: ${e.message}`] };
  }
  t.count += 1;
  if (t.first_ms === undefined) {
    t.first_ms = now;
    t.first_log_ns = Number(timestamp);
  }
  t.last_ms = now;
  t.last_log_ns = Number(timestamp);
  for (const e of decoded.errors) if (t.errors.length < 5) t.errors.push(e);
  t.last = decoded.message;
  if (t.first.length < 20) t.first.push(decoded.message);
});

setTimeout(() => {
  report.elapsed_ms = Date.now() - started;
  process.stdout.write(JSON.stringify(report) + "\n", () => {
    ws.once("close", () => process.exit(0));
    client.close(); // a clean close: the server sees the client go, not a reset
    setTimeout(() => process.exit(0), 2000);
  });
}, seconds * 1000);
