// Decoding a message from its channel's schema alone, as Foxglove does: ROS 1
// messages with Foxglove's own decoder (@foxglove/rosmsg,
// @foxglove/rosmsg-serialization), JSON messages validated against their
// JSON Schema (ajv). Shared by check-recording.mjs and check-live.mjs.

import { parse as parseRosmsg } from "@foxglove/rosmsg";
import { LazyMessageReader, MessageReader } from "@foxglove/rosmsg-serialization";
import Ajv2020 from "ajv/dist/2020.js";

const ajv = new Ajv2020({ strict: false });
// The numeric formats schemars writes for Rust's integer and float types.
const integer = (lo, hi) => ({
  type: "number",
  validate: (n) => Number.isInteger(n) && n >= lo && n <= hi,
});
for (const [name, lo, hi] of [
  ["uint8", 0, 255],
  ["uint16", 0, 65535],
  ["uint32", 0, 2 ** 32 - 1],
  ["uint64", 0, 2 ** 64],
  ["uint", 0, 2 ** 64],
  ["int32", -(2 ** 31), 2 ** 31 - 1],
  ["int64", -(2 ** 63), 2 ** 63],
]) {
  ajv.addFormat(name, integer(lo, hi));
}
ajv.addFormat("double", { type: "number", validate: Number.isFinite });
ajv.addFormat("float", { type: "number", validate: Number.isFinite });

/// A decoder `(bytes, textDecoder) => message` for a channel, with `kind`
/// "ros1" or "json"; throws if Foxglove could not decode the channel.
export function decoderFor(messageEncoding, schemaEncoding, schema) {
  const text = typeof schema === "string" ? schema : new TextDecoder().decode(schema);
  if (messageEncoding === "ros1" && schemaEncoding === "ros1msg") {
    const definitions = parseRosmsg(text);
    const reader = new MessageReader(definitions);
    const lazy = new LazyMessageReader(definitions);
    const decode = (bytes) => {
      const size = lazy.size(bytes);
      if (size !== bytes.byteLength) {
        throw new Error(`${bytes.byteLength} bytes, the definition reads ${size}`);
      }
      return reader.readMessage(bytes);
    };
    decode.kind = "ros1";
    return decode;
  }
  if (messageEncoding === "json" && schemaEncoding === "jsonschema") {
    const validate = ajv.compile(JSON.parse(text));
    const decode = (bytes, textDecoder) => {
      const value = JSON.parse(textDecoder.decode(bytes));
      if (!validate(value)) throw new Error(ajv.errorsText(validate.errors));
      return value;
    };
    decode.kind = "json";
    return decode;
  }
  throw new Error(`${messageEncoding} with a ${schemaEncoding} schema is not one Foxglove decodes`);
}

// JSON cannot hold a bigint, so u64 fields travel as decimal strings; a
// float64 array travels as the hex of its little-endian bytes, so that a
// comparison with the Rust reader is exact.
const hex = (array) => {
  const view = new DataView(new ArrayBuffer(8 * array.length));
  array.forEach((x, i) => view.setFloat64(8 * i, x, true));
  return Buffer.from(view.buffer).toString("hex");
};

// A side's named channels (a nested message: one float64 per channel, then
// the float64 array `unused`), in definition order, as one array.
const flatten = (nested) =>
  Object.values(nested).flatMap((v) => (v instanceof Float64Array ? [...v] : [v]));

/// A decoded sample as JSON can carry it; named channels become the hex of
/// the same bytes as the unnamed array, and `fields` lists their names.
export const plainSample = (message) => {
  const plain = {};
  for (const [k, v] of Object.entries(message)) {
    if (typeof v === "bigint") plain[k] = v.toString();
    else if (v instanceof Float64Array) plain[k] = hex(v);
    else if (typeof v === "object" && v !== null) {
      plain[k] = hex(flatten(v));
      plain.fields ??= Object.keys(v);
    } else plain[k] = v;
  }
  return plain;
};
