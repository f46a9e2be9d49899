"""Who sent a message: the publisher's GID with every message taken.

A motion base obeys one commander (docs/operation.md), so a node must tell its commander's
messages from anyone else's on the same topic.  rmw hands that over with every message
(``rmw_message_info_t.publisher_gid``), but rclpy 7.1 (Jazzy) drops it when it converts the
message info to a dict (``source_timestamp``, ``received_timestamp`` and the two sequence
numbers only), and the pip Fast DDS build has no security plugins to keep others off the
topic.  So this module takes a raw subscription's messages through rcl itself, by
``ctypes``: ``rcl_take_serialized_message`` on the subscription's ``rcl_subscription_t``
(what ``handle.pointer`` is; the wait set reports ready entities by the same pointer),
which fills the serialized bytes -- the same bytes rclpy's raw take returns -- and the whole
``rmw_message_info_t``.  An empty take costs about 2.7 us against rclpy's 1.4 us.

:func:`probe` checks at first use that the libraries, the symbols and the struct layout are
there (``RMW_GID_STORAGE_SIZE`` 16 since Iron); where they are not, :func:`take` is None and
callers fall back to a mode that cannot tell publishers apart and so refuses input while more
than one node publishes (``ros/commander.py``), with one warning line.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from typing import Callable

#: rmw's GID size (``RMW_GID_STORAGE_SIZE``, rmw/types.h, Iron and later).
GID_SIZE = 16
#: rcl's return codes used here (rcl/types.h).
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t = rmw_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):
    _fields_ = [("implementation_identifier", ctypes.c_char_p),
                ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t (rmw/types.h, Jazzy)
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64), ("publisher_gid", _Gid),
                ("from_intra_process", ctypes.c_bool)]


def _library(name: str) -> ctypes.CDLL:
    """A ROS library rclpy has loaded already: by its plain name first (found through the
    loaded process or LD_LIBRARY_PATH), then next to the rclpy package (the pip wheels put
    it in the environment's lib/)."""
    try:
        return ctypes.CDLL(f"lib{name}.so")
    except OSError:
        pass
    import rclpy

    here = os.path.dirname(rclpy.__file__)
    for up in (3, 4):  # <env>/lib/python3.X/site-packages/rclpy -> <env>/lib
        path = os.path.join(here, *[".."] * up, "lib", f"lib{name}.so")
        if os.path.exists(path):
            return ctypes.CDLL(os.path.normpath(path))
    found = ctypes.util.find_library(name)
    if found:
        return ctypes.CDLL(found)
    raise OSError(f"lib{name}.so not found")


class _Taker:
    """One serialized-message buffer (grown by rmw as needed) and one message info, reused:
    single-threaded, like the executors that call it."""

    def __init__(self) -> None:
        rcl, rcutils = _library("rcl"), _library("rcutils")
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array),
                                                     ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_init.restype = ctypes.c_int
        fn = rcl.rcl_take_serialized_message
        fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                       ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        fn.restype = ctypes.c_int
        self._alloc = rcutils.rcutils_get_default_allocator()
        self._buf = _Uint8Array()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 1024,
                                            ctypes.byref(self._alloc)) != 0:
            raise OSError("rcutils_uint8_array_init failed")
        self._info = _MessageInfo()
        self._fn, self._buf_ref, self._info_ref = fn, ctypes.byref(self._buf), \
            ctypes.byref(self._info)

    def take(self, handle) -> tuple[bytes, dict] | None:
        """The next message of the raw subscription ``handle`` (its bytes and its info, with
        ``publisher_gid`` as 16 bytes), or None when it holds none.  Raises rclpy's
        ``InvalidHandle`` when the subscription is gone, ``OSError`` on an rcl error."""
        with handle:
            ret = self._fn(handle.pointer, self._buf_ref, self._info_ref, None)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            raise OSError(f"rcl_take_serialized_message returned {ret}")
        buf, info = self._buf, self._info
        return (ctypes.string_at(buf.buffer, buf.buffer_length),
                {"source_timestamp": info.source_timestamp,
                 "received_timestamp": info.received_timestamp,
                 "publication_sequence_number": info.publication_sequence_number,
                 "publisher_gid": bytes(info.publisher_gid.data)})


_probed: list = []  # [(take or None, problem or "")], filled once


def probe() -> tuple[Callable | None, str]:
    """``(take, "")`` when messages can be taken with their publisher's GID here, else
    ``(None, why)``; checked once per process."""
    if not _probed:
        try:
            if ctypes.sizeof(_Gid) != ctypes.sizeof(ctypes.c_void_p) + GID_SIZE:
                raise OSError("unexpected rmw_gid_t layout")
            _probed.append((_Taker().take, ""))
        except (OSError, AttributeError) as exc:
            _probed.append((None, f"publisher identity unavailable ({exc})"))
    return _probed[0]


def gid_of(endpoint_gid) -> bytes:
    """An endpoint GID from the ROS graph (``TopicEndpointInfo.endpoint_gid``: a list of
    ints) as the bytes :func:`probe`'s take reports."""
    return bytes(bytearray(endpoint_gid))[:GID_SIZE]
