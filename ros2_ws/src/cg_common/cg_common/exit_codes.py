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

"""
Exit codes of the graph's processes, the supervisor and the bag tools (one list; docs/faults.md).

A node and the supervisor use the same number for the same outcome, so the supervisor passes a
node's verdict on unchanged. 128 + N: ended by signal N (the supervisor only; a node ended by a
signal exits 0).

``replay`` and ``reindex`` run outside the graph and the supervisor never passes their codes on.
Their 2 is the graph's (bad input, nothing done); replay's 3 and 4 are documented meanings of its
own (its ``--help`` and module docstring), kept as users script against them: they have their
own names here (``EXIT_REPLAY_*``), never to be read as ``EXIT_BASELINE_LOST`` /
``EXIT_GRAPH_INCOMPLETE``.
"""
from __future__ import annotations

__all__ = ['EXIT_BAD_INPUT', 'EXIT_BAD_PARAMETERS', 'EXIT_BASELINE_LOST', 'EXIT_DISK_FULL',
           'EXIT_GRAPH_INCOMPLETE', 'EXIT_NODE_DIED', 'EXIT_NO_FREE_DOMAIN', 'EXIT_OK',
           'EXIT_OTHER_GRAPH', 'EXIT_REPLAY_NO_ANSWER', 'EXIT_REPLAY_NO_SUBSCRIBER',
           'EXIT_TIMEOUT', 'EXIT_WRITE_ERROR']

#: The run completed.
EXIT_OK = 0
#: A node whose loss ends the run died (recorder, or a node that used up its respawns).
EXIT_NODE_DIED = 1
#: Bad parameters or arguments: nothing was started.
EXIT_BAD_PARAMETERS = 2
#: The baseline stopped answering (or its process died): the run ended.
EXIT_BASELINE_LOST = 3
#: The graph did not come up within start_timeout_s.
EXIT_GRAPH_INCOMPLETE = 4
#: Another cg-mrac graph is on this ROS domain: refused before step 0.
EXIT_OTHER_GRAPH = 5
#: The recorder's disk is full: recording stopped, the run stopped cleanly.
EXIT_DISK_FULL = 6
#: The recorder could not write for another reason: the bag is finished as far as possible.
EXIT_WRITE_ERROR = 7
#: ``--domain auto``: every ROS_DOMAIN_ID of the range is held by another run on this machine.
EXIT_NO_FREE_DOMAIN = 8
#: The supervisor's wall-time limit was reached.
EXIT_TIMEOUT = 124

# The bag tools (replay, reindex).
#: replay, reindex: unusable input (option, bag, topic; reindex: also cannot write), one line.
EXIT_BAD_INPUT = EXIT_BAD_PARAMETERS
#: replay: no subscriber / no lock-step consumer within ``--wait-timeout-s``.
EXIT_REPLAY_NO_SUBSCRIBER = 3
#: replay, lock-step: no answer within ``--lockstep-timeout-s``.
EXIT_REPLAY_NO_ANSWER = 4
