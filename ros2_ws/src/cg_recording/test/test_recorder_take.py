# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""``recorder_node.take_serialized``: the recorder's one use of rclpy's subscription handle."""
from __future__ import annotations

from cg_recording.recorder_node import take_serialized


class _Handle:
    """Stands in for rclpy's C subscription handle: a context manager with take_message."""

    def __init__(self, queued: list[bytes]) -> None:
        self.queued = list(queued)
        self.held = 0
        self.calls: list[tuple[object, bool]] = []

    def __enter__(self) -> '_Handle':
        self.held += 1
        return self

    def __exit__(self, *exc: object) -> None:
        self.held -= 1

    def take_message(self, msg_type: object, raw: bool):
        assert self.held == 1, 'taken outside "with sub.handle"'
        self.calls.append((msg_type, raw))
        return (self.queued.pop(0), object()) if self.queued else None


class _Sub:
    msg_type = object()

    def __init__(self, handle: object) -> None:
        self.handle = handle


def test_takes_serialized_messages_up_to_the_limit_under_the_handle() -> None:
    handle = _Handle([b'a', b'b', b'c'])
    sub = _Sub(handle)
    assert take_serialized(sub, 2) == [b'a', b'b']
    assert take_serialized(sub, 10) == [b'c']
    assert take_serialized(sub, 10) == []
    assert all(call == (sub.msg_type, True) for call in handle.calls)
    assert handle.held == 0


def test_no_binding_means_none_so_the_executor_delivers() -> None:
    class Bare:
        def __enter__(self) -> 'Bare':
            return self

        def __exit__(self, *exc: object) -> None:
            pass

    assert take_serialized(_Sub(Bare()), 10) is None
