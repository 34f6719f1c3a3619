"""Protobuf messages of a job file decoded with the schema the file itself carries (a
FileDescriptorSet, as Foxglove's schemas are published), into plain dicts for reading and tests.

Decoding is strict: a message that does not parse under its schema, or does not encode back to the
same bytes, is an error.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Any


@lru_cache(maxsize=64)
def message_class(schema_name: str, schema_data: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def decode(schema_name: str, schema_data: bytes, data: bytes) -> dict[str, Any]:
    """One message as a dict with every field (bytes as base64, times as RFC 3339 text)."""
    from google.protobuf import json_format
    msg = message_class(schema_name, bytes(schema_data)).FromString(bytes(data))
    if msg.SerializeToString(deterministic=True) != bytes(data):
        raise ValueError(f"a {schema_name} message does not encode back to its bytes")
    return json_format.MessageToDict(msg, preserving_proto_field_name=True,
                                     always_print_fields_with_no_presence=True)
