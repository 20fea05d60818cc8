// Read every message of the given .mcap files with Foxglove's @mcap/core (indexed reader, chunk
// CRCs checked) and decode it with @foxglove/rosmsg2-serialization from the schema text.
// Prints one line per file; exits 1 if a message does not decode or the count differs.
import { McapIndexedReader } from '@mcap/core';
import { parse } from '@foxglove/rosmsg';
import { MessageReader } from '@foxglove/rosmsg2-serialization';
import { open } from 'node:fs/promises';

async function readable(path) {
  const fh = await open(path, 'r');
  const size = (await fh.stat()).size;
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
}
let bad = 0;
for (const path of process.argv.slice(2)) {
  const reader = await McapIndexedReader.Initialize({ readable: await readable(path) });
  const readers = new Map();
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(id, new MessageReader(defs));
  }
  let n = 0;
  for await (const msg of reader.readMessages()) {
    const decoded = readers.get(msg.channelId).readMessage(msg.data);
    if (decoded === undefined) bad++;
    n++;
  }
  const stated = Number(reader.statistics.messageCount);
  if (n !== stated) { bad++; }
  console.log(`${path}: ${n} messages decoded (statistics ${stated}), profile ${reader.header.profile}`);
}
process.exit(bad ? 1 : 0);
