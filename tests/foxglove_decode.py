"""Foxglove's messages decoded as a Foxglove client would: protobuf classes built from the schema
each channel carries (a FileDescriptorSet, Foxglove's own .proto files), JSON for JSON channels."""

from __future__ import annotations

import json

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


class Decoder:
    def __init__(self):
        self._classes: dict[tuple[str, bytes], type] = {}

    def decode(self, schema_name: str, encoding: str, schema_data: bytes, data: bytes):
        if encoding in ("json", "jsonschema"):
            return json.loads(data)
        key = (schema_name, schema_data)
        cls = self._classes.get(key)
        if cls is None:
            files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
            pool = descriptor_pool.DescriptorPool()
            for f in files.file:
                pool.Add(f)
            cls = self._classes[key] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
        return cls.FromString(data)


def read_mcap(path) -> dict[str, list[tuple[int, object]]]:
    """Every message of an MCAP file, decoded: topic -> [(log time ns, message)]."""
    from mcap.reader import make_reader
    decoder, out = Decoder(), {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoder.decode(
                schema.name, schema.encoding if channel.message_encoding != "json" else "json",
                schema.data, message.data)))
    return out
