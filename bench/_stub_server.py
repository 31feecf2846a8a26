"""``bilatune serve`` with the solver pool answering at once (a canned tune), for
bench/server_share.py: what the server process costs per request without its workers.

usage: python bench/_stub_server.py PORT REPLY_FILE
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any


def main() -> None:
    from bilatune.app import workers
    from bilatune.app.server import serve
    from bilatune.app.settings import Settings

    reply = Path(sys.argv[2]).read_bytes()

    async def run(self: Any, job: str, payload: dict[str, Any], **_: Any) -> bytes:
        return reply

    workers.SolverPool.run = run  # type: ignore[method-assign]
    serve(Settings(port=int(sys.argv[1]), workers=1))


if __name__ == "__main__":
    main()
