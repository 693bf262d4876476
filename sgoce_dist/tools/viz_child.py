"""The monitor's re-simulation process: ``python -m sgoce_dist.tools.viz_child``.

Reads msgpack requests on stdin (``{"key", "experiment", "genome", "seed"}``; ``None``
stops), answers msgpack replies on stdout (see :func:`sgoce_dist.sim.resim.serve`). Only
this process imports the simulator; the coordinator never does.

Why a plain subprocess speaking msgpack rather than ``multiprocessing`` (spawn): spawn
re-imports the parent's ``__main__`` in the child (a script without a ``__main__`` guard
would run again) and pickles its messages; a fresh interpreter with msgpack on pipes has
neither problem and uses the same wire discipline as the rest of the runtime.
"""

from __future__ import annotations

import sys
from typing import Any

import msgpack

from ..coordinator.viz_data import messages


class _In:
    def __init__(self, stream: Any) -> None:
        self.it = messages(stream)

    def get(self) -> Any:
        return next(self.it, None)


class _Out:
    def __init__(self, stream: Any) -> None:
        self.stream = stream

    def put(self, obj: Any) -> None:
        self.stream.write(msgpack.packb(obj, use_bin_type=True))
        self.stream.flush()


def main() -> int:
    out = _Out(sys.stdout.buffer)
    sys.stdout = sys.stderr  # nothing else may write to the reply stream
    try:
        from ..sim import resim
    except Exception as exc:  # no MuJoCo on this machine, typically
        out.put({"key": None, "fatal": f"{type(exc).__name__}: {exc}"})
        return 1
    resim.serve(_In(sys.stdin.buffer), out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
