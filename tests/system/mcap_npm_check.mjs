// Reads an MCAP file with the MCAP TypeScript library (@mcap/core's McapIndexedReader over
// @mcap/nodejs's FileHandleReadable), validating every chunk's CRC, and prints JSON:
//   {"channels":[{topic, message_encoding, schema_name, schema_encoding, message_count, bytes}],
//    "message_count", "read_all", "crc_validated", "error"?}
// channels sorted by topic. Exit 0 when the file was read whole, 1 otherwise.
// Usage: node mcap_npm_check.mjs FILE   (run from a directory whose node_modules has the packages)
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";

const file = process.argv[2];
const handle = await open(file, "r");
const out = { channels: [], message_count: 0, read_all: false, crc_validated: false };
try {
  const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle) });
  const counts = new Map();
  for await (const message of reader.readMessages({ validateCrcs: true })) {
    const c = counts.get(message.channelId) ?? { n: 0, bytes: 0 };
    c.n += 1;
    c.bytes += message.data.byteLength;
    counts.set(message.channelId, c);
    out.message_count += 1;
  }
  // No exception while reading with validateCrcs: every chunk's CRC matched.
  out.crc_validated = true;
  for (const [id, channel] of reader.channelsById) {
    const schema = reader.schemasById.get(channel.schemaId);
    const c = counts.get(id) ?? { n: 0, bytes: 0 };
    out.channels.push({
      topic: channel.topic,
      message_encoding: channel.messageEncoding,
      schema_name: schema ? schema.name : "",
      schema_encoding: schema ? schema.encoding : "",
      message_count: c.n,
      bytes: c.bytes,
    });
  }
  out.channels.sort((a, b) => (a.topic < b.topic ? -1 : a.topic > b.topic ? 1 : 0));
  const expected = reader.statistics ? Number(reader.statistics.messageCount) : -1;
  out.read_all = expected === out.message_count;
} catch (error) {
  out.error = String(error && error.message ? error.message : error);
} finally {
  await handle.close();
}
console.log(JSON.stringify(out));
process.exit(out.read_all && out.crc_validated ? 0 : 1);
