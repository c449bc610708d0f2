// Read an MCAP file with the TypeScript @mcap/core readers that Foxglove is built on and print,
// as JSON: per topic the message count, the first and last decoded payloads and log times, for
// the indexed reader (McapIndexedReader, summary + chunk indexes) and the stream reader
// (McapStreamReader, every record front to back). Usage: node mcap_ts_read.mjs FILE
import { open } from "node:fs/promises";
import { readFileSync } from "node:fs";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

const file = process.argv[2];
const decompressHandlers = await loadDecompressHandlers();
const text = new TextDecoder();

function add(out, topic, logTime, data) {
  const t = (out[topic] ??= { count: 0, first: null, last: null, first_log_time: null, last_log_time: null });
  const payload = JSON.parse(text.decode(data));
  if (t.count === 0) { t.first = payload; t.first_log_time = logTime.toString(); }
  t.last = payload; t.last_log_time = logTime.toString();
  t.count += 1;
}

const fh = await open(file, "r");
const size = (await fh.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await fh.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const indexed = {};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
for await (const m of reader.readMessages()) {
  add(indexed, reader.channelsById.get(m.channelId).topic, m.logTime, m.data);
}
const stats = reader.statistics ? { message_count: reader.statistics.messageCount.toString(),
  chunk_count: reader.statistics.chunkCount } : null;
await fh.close();

const stream = {};
const channels = new Map();
const sr = new McapStreamReader({ decompressHandlers, validateCrcs: true });
sr.append(readFileSync(file));
let rec, records = 0, footer = false;
while ((rec = sr.nextRecord()) !== undefined) {
  records += 1;
  if (rec.type === "Channel") channels.set(rec.id, rec.topic);
  if (rec.type === "Message") add(stream, channels.get(rec.channelId), rec.logTime, rec.data);
  if (rec.type === "Footer") footer = true;
}
console.log(JSON.stringify({ indexed, stream, statistics: stats, records, footer, done: sr.done() }));
