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

"""Console script ``paper_repro``: ``cg_analysis.paper_repro.main`` (see ``cg_common.entry``)."""
from __future__ import annotations

from typing import Any, Callable, NoReturn

from cg_common.entry import run_tool


def _load() -> Callable[[], Any]:
    # Imported inside run_tool: a Ctrl-C during the imports is one line, exit 130, too.
    from cg_analysis.paper_repro import main as paper_repro_main
    return paper_repro_main


def main() -> NoReturn:
    """Run ``cg_analysis.paper_repro.main``; Ctrl-C (also in its imports): one line, exit 130."""
    run_tool(_load)


if __name__ == '__main__':
    main()
