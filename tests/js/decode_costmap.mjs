// Decode a glareguard Costmap payload (msgpack) without any Python: arrays are {dtype, shape, data}
// with little-endian C-order bytes. Prints a JSON summary that the pytest side compares.
import { readFileSync } from "node:fs";
import { decode } from "@msgpack/msgpack";

const TYPED = {
  uint8: Uint8Array,
  int8: Int8Array,
  uint16: Uint16Array,
  float32: Float32Array,
  float64: Float64Array,
};

function toArray(field) {
  const Ctor = TYPED[field.dtype];
  if (!Ctor) throw new Error(`unknown dtype ${field.dtype}`);
  const n = field.shape.reduce((a, b) => a * b, 1);
  const bytes = field.data; // Uint8Array view from @msgpack/msgpack
  if (bytes.byteLength !== n * Ctor.BYTES_PER_ELEMENT) throw new Error("byte count does not match shape");
  // copy to an aligned buffer (the view may start at any offset); this host is little-endian like the wire
  const aligned = new Uint8Array(bytes).buffer;
  return { values: new Ctor(aligned), shape: field.shape, dtype: field.dtype };
}

const msg = decode(readFileSync(process.argv[2]));
if (msg.type !== "Costmap") throw new Error(`expected a Costmap, got ${msg.type}`);
const costs = toArray(msg.costs);
const occ = toArray(msg.occupancy);
const histogram = {};
for (const v of costs.values) histogram[v] = (histogram[v] ?? 0) + 1;
let occMin = 127;
let occMax = -128;
for (const v of occ.values) {
  occMin = Math.min(occMin, v);
  occMax = Math.max(occMax, v);
}
console.log(
  JSON.stringify({
    type: msg.type,
    robot_id: msg.header.robot_id,
    seq: msg.header.seq,
    schema_version: msg.header.schema_version,
    gated: msg.gated,
    reliability_seq: msg.reliability_seq,
    reliability_offset_ms: msg.reliability_offset_ms,
    resolution_m: msg.resolution_m,
    origin_xy_m: msg.origin_xy_m,
    shape: costs.shape,
    occupancy_dtype: occ.dtype,
    occupancy_range: [occMin, occMax],
    lethal: histogram[254] ?? 0,
    unknown: histogram[255] ?? 0,
    free: histogram[0] ?? 0,
    method: msg.method,
    fallback: msg.fallback,
  }),
);
