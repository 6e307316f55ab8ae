// Decode an MCAP bag with Foxglove's own readers and print its messages as JSON.
//
//   node decode.mjs BAG.mcap
//
// Reads the file twice, as Foxglove/Lichtblick can: front to back with McapStreamReader (every
// record, CRCs checked), and through the summary and chunk indexes with McapIndexedReader (what
// the app uses to seek). Each channel's ros2msg schema is parsed with @foxglove/rosmsg and its
// CDR messages decoded with @foxglove/rosmsg2-serialization. Output (stdout, one JSON object):
//   {"channels": {topic: {"schema": name, "encoding": ..., "count": n}},
//    "messages": [{"topic": t, "log_time": "ns", "message": {...}}, ...],
//    "indexed_counts": {topic: n}}
// bigints become decimal strings, typed arrays plain arrays; NaN and infinities are refused
// (JSON cannot carry them).
import { readFileSync } from 'node:fs';

import { McapIndexedReader, McapStreamReader } from '@mcap/core';
import { parse } from '@foxglove/rosmsg';
import { MessageReader } from '@foxglove/rosmsg2-serialization';

function plain(value) {
  if (typeof value === 'bigint') return value.toString();
  if (typeof value === 'number' && !Number.isFinite(value)) {
    throw new Error(`non-finite number ${value} cannot be written as JSON`);
  }
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === 'object') {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

function readerFor(schema) {
  if (schema.encoding !== 'ros2msg') {
    throw new Error(`schema ${schema.name}: encoding ${schema.encoding}, expected ros2msg`);
  }
  const text = new TextDecoder().decode(schema.data);
  return new MessageReader(parse(text, { ros2: true }));
}

async function main() {
  const path = process.argv[2];
  if (!path) throw new Error('usage: node decode.mjs BAG.mcap');
  const bytes = new Uint8Array(readFileSync(path));

  const schemas = new Map();
  const channels = new Map();
  const readers = new Map();
  const messages = [];
  const stream = new McapStreamReader({ validateCrcs: true });
  stream.append(bytes);
  for (let record; (record = stream.nextRecord()) !== undefined;) {
    if (record.type === 'Schema') schemas.set(record.id, record);
    else if (record.type === 'Channel') {
      channels.set(record.id, record);
      readers.set(record.id, readerFor(schemas.get(record.schemaId)));
    } else if (record.type === 'Message') {
      const channel = channels.get(record.channelId);
      if (channel.messageEncoding !== 'cdr') {
        throw new Error(`${channel.topic}: message encoding ${channel.messageEncoding}`);
      }
      const message = readers.get(record.channelId).readMessage(record.data);
      messages.push({ topic: channel.topic, log_time: record.logTime.toString(),
                      message: plain(message) });
    }
  }
  if (!stream.done()) throw new Error(`${path}: MCAP stream ended early`);

  const readable = {
    size: async () => BigInt(bytes.byteLength),
    read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
  };
  const indexed = await McapIndexedReader.Initialize({ readable });
  const indexedCounts = {};
  for await (const record of indexed.readMessages()) {
    const topic = indexed.channelsById.get(record.channelId).topic;
    indexedCounts[topic] = (indexedCounts[topic] ?? 0) + 1;
  }

  const out = { channels: {}, messages, indexed_counts: indexedCounts };
  for (const [id, channel] of channels) {
    const schema = schemas.get(channel.schemaId);
    out.channels[channel.topic] = {
      schema: schema.name, encoding: schema.encoding,
      count: Number(indexed.statistics?.channelMessageCounts.get(id) ?? 0n),
    };
  }
  process.stdout.write(JSON.stringify(out));
}

main().catch((err) => {
  process.stderr.write(`decode.mjs: ${err.stack ?? err}\n`);
  process.exit(1);
});
