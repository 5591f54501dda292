"""Message definitions and type hashes of ROS 2 Jazzy types, from the ``rosbags`` typestore.

A rosbag2 MCAP channel needs the type's ``.msg`` text with every dependency appended (the
``ros2msg`` schema encoding) and its ``RIHS01_`` type hash; a reader needs a typestore that
knows every type in a bag, including custom types whose definition only the bag carries.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Iterable
from typing import Any

from ..core.errors import BagError

__all__ = ['jazzy_typestore', 'message_definition', 'typestore_for', 'is_known_type',
           'message_class']


@functools.lru_cache(maxsize=1)
def jazzy_typestore() -> Any:
    """The rosbags typestore of ROS 2 Jazzy's standard types (built once, ~0.07 s)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def is_known_type(msgtype: str) -> bool:
    """Whether ``msgtype`` (``pkg/msg/Name``) is a standard Jazzy type."""
    return msgtype in jazzy_typestore().fielddefs


def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg definition text with dependencies, RIHS01 type hash) of a Jazzy type.

    Raises:
        BagError: The type is not a standard ROS 2 Jazzy type.
    """
    store = jazzy_typestore()
    if msgtype not in store.fielddefs:
        raise BagError(f'unknown message type {msgtype!r}: not a standard ROS 2 Jazzy type, so '
                       'its definition cannot be written to the bag')
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


def typestore_for(schemas: Iterable[tuple[str, str, str]], source: str
                  ) -> tuple[Any, dict[str, str]]:
    """A typestore that can decode every type of a bag.

    Args:
        schemas: (type name, schema encoding, definition text) of the bag's schemas.
        source: The bag, for messages.

    Returns:
        (typestore, {type name: why it cannot be decoded}) -- the second mapping lists the types
        that are neither standard nor defined by the bag; decoding them raises later, and only
        if a command needs them.
    """
    store = jazzy_typestore()
    unknown = [(name, enc, text) for name, enc, text in schemas if name not in store.fielddefs]
    if not unknown:
        return store, {}
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    custom = get_typestore(Stores.ROS2_JAZZY)
    problems: dict[str, str] = {}
    for name, encoding, text in unknown:
        try:
            if encoding == 'ros2msg' and text.strip():
                custom.register(get_types_from_msg(text, name))
            elif encoding == 'ros2idl' and text.strip():
                custom.register(get_types_from_idl(text))
            else:
                problems[name] = (f'unknown message type {name!r}: not a standard ROS 2 Jazzy '
                                  f'type and {source} carries no definition for it')
        except Exception as exc:  # noqa: BLE001 - rosbags' parsers raise many types on bad text
            problems[name] = (f'unknown message type {name!r}: its definition in {source} does '
                              f'not parse ({type(exc).__name__}: {exc})')
    return custom, problems


def message_class(msgtype: str) -> Any:
    """The installed ROS 2 Python message class of ``pkg/msg/Name``, or None if there is none."""
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(parts):
        return None
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError, ValueError):
        return None
