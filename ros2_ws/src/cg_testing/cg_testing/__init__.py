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
Test support shared by tests/ and bench/ (as rosbag2_test_common is for rosbag2).

``recording``: a synthetic publisher of the graph's topics, recorder start and stop, a short
recorded graph run; ``probe``: a subscriber process that keeps every message it takes;
``hostile``: a neighbour that floods or sends oversized messages; ``tmpfs``: a small mounted
disk for the disk-full tests.
"""
