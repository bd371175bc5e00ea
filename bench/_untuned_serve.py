"""``seamteach serve`` with glibc's allocator left as it is (no arena cap, no trimming):
the soak's baseline (bench/soak.py --baseline), as the server ran before backend/runtime/memory.py.

    python bench/_untuned_serve.py serve --port 8000 --data DIR
"""

from __future__ import annotations

import sys

import backend.runtime.memory


class _NoTrimmer:
    def __init__(self, *_args: object, **_kwargs: object) -> None:
        pass

    def start(self) -> _NoTrimmer:
        return self

    def stop(self) -> None:
        pass


backend.runtime.memory.limit_arenas = lambda count=2: False  # type: ignore[assignment]
backend.runtime.memory.Trimmer = _NoTrimmer  # type: ignore[assignment,misc]

if __name__ == "__main__":
    from backend.cli import main

    sys.argv = ["seamteach", *sys.argv[1:]]
    main()
